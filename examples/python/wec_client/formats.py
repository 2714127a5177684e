"""The project's estimates CSV, written exactly as the Rust recorder (``wec-record``) writes it.

Columns ``t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq``; ``t_s`` is the sample time in
exact decimal seconds from the integer nanoseconds (:func:`t_s_text`), every float is formatted
as Rust's ``{}`` formats an ``f64`` (:func:`rust_f64`), so a file written here and one written
by ``wec-record`` over the same estimates are identical byte for byte and parse back to the same
bits.

This module needs only the standard library.
"""

from __future__ import annotations

import ctypes
import decimal
import math
import os
from types import TracebackType
from typing import IO, Any, Iterable, Optional, Tuple, Type, Union

__all__ = [
    "ESTIMATE_CSV_COLUMNS",
    "CSV_HEADER",
    "t_s_text",
    "rust_f64",
    "estimate_csv_row",
    "EstimateCsvWriter",
    "write_estimates_csv",
]

#: The columns of ``wec-record --topic estimate``.
ESTIMATE_CSV_COLUMNS: Tuple[str, ...] = (
    "t_s",
    "f_ex_n",
    "v_mps",
    "z_m",
    "var_f_ex",
    "var_v",
    "nis",
    "flags",
    "seq",
)
#: The header line of the estimates CSV (without the newline).
CSV_HEADER = ",".join(ESTIMATE_CSV_COLUMNS)


def t_s_text(sample_time_ns: int) -> str:
    """The ``t_s`` column of the project's CSV files: the sample time in seconds, written
    exactly from the integer nanoseconds (``9000000`` -> ``0.009``, ``1500000000`` -> ``1.5``,
    ``0`` -> ``0``), as ``wec-formats`` writes it, so the files are textually identical."""
    secs, frac = divmod(int(sample_time_ns), 1_000_000_000)
    if frac == 0:
        return str(secs)
    return f"{secs}.{frac:09d}".rstrip("0")


def rust_f64(x: float) -> str:
    """``x`` formatted as Rust's ``{}`` Display formats an ``f64``.

    The shortest digits that round-trip (as Python's ``repr``), but never in exponent notation:
    ``1e-07`` -> ``0.0000001``, ``1.0`` -> ``1``, ``-0.0`` -> ``-0``, ``nan`` -> ``NaN``,
    ``inf`` -> ``inf``. So CSV files written here are textually identical to the project's Rust
    recorders, and parse back to the same bits. Accepts anything ``float()`` accepts (numpy
    scalars included).
    """
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    sign, digits, point = _shortest_digits(x)
    if not digits:
        return sign + "0"
    if point <= 0:
        return f"{sign}0.{'0' * -point}{digits}"
    if point >= len(digits):
        return sign + digits + "0" * (point - len(digits))
    return f"{sign}{digits[:point]}.{digits[point:]}"


def _split(text: str) -> Tuple[str, str, int]:
    """``[-]d.ddd[e±x]`` -> (sign, significant digits without leading/trailing zeros, number of
    digits before the decimal point)."""
    sign = ""
    if text.startswith("-"):
        sign, text = "-", text[1:]
    mantissa, _, exponent = text.partition("e")
    int_part, _, frac_part = mantissa.partition(".")
    digits = int_part + frac_part
    point = len(int_part) + (int(exponent) if exponent else 0)
    stripped = digits.lstrip("0")
    point -= len(digits) - len(stripped)
    return sign, stripped.rstrip("0"), point


def _shortest_digits(x: float) -> Tuple[str, str, int]:
    """The shortest round-tripping digits of ``x`` as Rust chooses them.

    Python's ``repr`` and Rust both print the shortest digit string that parses back to ``x``
    and, of those, the one closest to ``x``'s exact value. They differ only on an exact tie
    (``x``'s exact decimal expansion is those digits followed by a single 5): Python rounds
    half to even, Rust rounds half up (away from zero).
    """
    sign, digits, point = _split(repr(x))
    exact = decimal.Decimal(x).as_tuple()  # exact: every binary64 has a finite expansion
    exact_digits = "".join(map(str, exact.digits)).rstrip("0")
    n = len(digits)
    if len(exact_digits) == n + 1 and exact_digits.endswith("5"):
        exact_point = len(exact.digits) + int(exact.exponent)
        up = str(int(exact_digits[:n]) + 1)
        # exponent of the candidate: its n digits end one place above the exact last digit
        candidate = f"{sign}{up}e{exact_point - n}"
        if float(candidate) == x:
            return _split(candidate)
    return sign, digits, point


def _get(est: Any, name: str) -> Any:
    """Field ``name`` of an ``Estimate`` structure or of a numpy record of ``ESTIMATE_DTYPE``
    (whose attributes are numpy's, e.g. ``flags``: fields are read by index)."""
    if isinstance(est, ctypes.Structure):
        return getattr(est, name)
    return est[name]


def estimate_csv_row(est: Any) -> str:
    """One row of the estimates CSV (without the newline) for ``est``, an ``Estimate`` or a
    numpy record of ``ESTIMATE_DTYPE``."""
    return (
        f"{t_s_text(_get(est, 'sample_time_ns'))},{rust_f64(_get(est, 'f_ex_n'))},"
        f"{rust_f64(_get(est, 'v_mps'))},{rust_f64(_get(est, 'z_m'))},"
        f"{rust_f64(_get(est, 'var_f_ex_n2'))},{rust_f64(_get(est, 'var_v_m2ps2'))},"
        f"{rust_f64(_get(est, 'nis'))},{int(_get(est, 'flags'))},{int(_get(est, 'seq'))}"
    )


class EstimateCsvWriter:
    """Writes estimates to a CSV file in ``wec-record``'s format: the header at creation, then
    one row per :meth:`write`. A context manager; :meth:`close` flushes and closes the file."""

    def __init__(self, path: Union[str, "os.PathLike[str]"], buffering: int = 1 << 16) -> None:
        self.path = os.fspath(path)
        self._file: Optional[IO[str]] = open(self.path, "w", buffering=buffering)
        self._file.write(CSV_HEADER + "\n")
        #: Rows written so far.
        self.rows = 0

    def write(self, est: Any) -> None:
        """Appends one row for ``est`` (an ``Estimate`` or a numpy record of
        ``ESTIMATE_DTYPE``)."""
        if self._file is None:
            raise ValueError(f"EstimateCsvWriter({self.path!r}) is closed")
        self._file.write(estimate_csv_row(est) + "\n")
        self.rows += 1

    def write_all(self, estimates: Iterable[Any]) -> None:
        """Appends one row per estimate (structures, or a numpy array of ``ESTIMATE_DTYPE``)."""
        for est in estimates:
            self.write(est)

    def close(self) -> None:
        """Flushes and closes the file (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "EstimateCsvWriter":
        return self

    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()


def write_estimates_csv(path: Union[str, "os.PathLike[str]"], estimates: Iterable[Any]) -> int:
    """Writes ``estimates`` (structures, or a numpy array of ``ESTIMATE_DTYPE``) to ``path`` in
    ``wec-record``'s format; returns the number of rows."""
    with EstimateCsvWriter(path) as w:
        w.write_all(estimates)
        return w.rows
