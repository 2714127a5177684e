"""The wire contract of the WEC estimation service, for Python clients (ctypes).

Mirrors ``messages/src/lib.rs`` (crate ``wec-messages``, the source of truth) and
``messages/include/wec_messages.h``; ``messages/README.md`` documents every field. iceoryx2
identifies a payload by its type name, size and alignment: each structure's ``type_name()`` is
the Rust ``#[type_name]``, and the bindings take size and alignment from ctypes. The test
``tests/tests/python_client.rs`` checks every size, alignment and field offset below against the
Rust types.

This module only needs the standard library; ``controller.py`` shows how to use it with the
``iceoryx2`` package (``pip install iceoryx2==0.10.0``).
"""

import ctypes
import decimal
import math

_u64 = ctypes.c_uint64
_u32 = ctypes.c_uint32
_f64 = ctypes.c_double


class SensorSample(ctypes.Structure):
    """One sensor sample of one WEC, on ``wec/{id}/sensors``. 48 bytes, alignment 8."""

    _fields_ = [
        ("seq", _u64),  # +1 per sample of this WEC, from 0
        ("sample_time_ns", _u64),  # ns, publisher time base
        ("send_time_ns", _u64),  # ns, CLOCK_MONOTONIC at send
        ("z_m", _f64),  # m, measured heave position
        ("f_em_n", _f64),  # N, measured PTO force
        ("wec_id", _u32),
        ("flags", _u32),  # SENSOR_* validity bits
    ]

    @staticmethod
    def type_name() -> str:
        return "wec::SensorSample.v1"


class Estimate(ctypes.Structure):
    """One state estimate of one WEC, on ``wec/{id}/estimate/{ekf,kf}``. 120 bytes, alignment 8."""

    _fields_ = [
        ("seq", _u64),  # seq of the sensor sample it was computed from
        ("sample_time_ns", _u64),  # that sample's sample_time_ns
        ("sensor_send_time_ns", _u64),  # that sample's send_time_ns (CLOCK_MONOTONIC)
        ("receive_time_ns", _u64),  # CLOCK_MONOTONIC, estimator received the sample
        ("send_time_ns", _u64),  # CLOCK_MONOTONIC, this estimate sent
        ("f_ex_n", _f64),  # N, wave excitation force
        ("v_mps", _f64),  # m/s, heave velocity
        ("z_m", _f64),  # m, heave position
        ("var_f_ex_n2", _f64),  # N^2
        ("var_v_m2ps2", _f64),  # (m/s)^2
        ("var_z_m2", _f64),  # m^2
        ("innovation_m", _f64),  # m, 0 if no update
        ("nis", _f64),  # normalized innovation squared, 0 if no update
        ("wec_id", _u32),
        ("filter_kind", _u32),  # FILTER_KIND_EKF or FILTER_KIND_KF
        ("flags", _u32),  # ESTIMATE_* status bits
        ("_reserved", _u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "wec::Estimate.v1"


class PlantTruth(ctypes.Structure):
    """The plant's ground truth (simulation only), on ``wec/{id}/truth``. 80 bytes, alignment 8."""

    _fields_ = [
        ("seq", _u64),
        ("sample_time_ns", _u64),
        ("send_time_ns", _u64),
        ("eta_m", _f64),  # m, wave surface elevation
        ("f_ex_n", _f64),  # N, true excitation force
        ("z_m", _f64),
        ("v_mps", _f64),
        ("f_em_n", _f64),
        ("power_w", _f64),
        ("wec_id", _u32),
        ("_reserved", _u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "wec::PlantTruth.v1"


class EstimatorStatus(ctypes.Structure):
    """Estimator heartbeat (1 Hz), on ``wec/{id}/status/{ekf,kf}``. 144 bytes, alignment 8."""

    _fields_ = [
        ("send_time_ns", _u64),
        ("uptime_ns", _u64),
        ("received", _u64),
        ("used", _u64),
        ("rejected", _u64),
        ("dropped", _u64),
        ("gap_filled", _u64),
        ("gated", _u64),
        ("resets", _u64),
        ("published", _u64),
        ("last_seq", _u64),
        ("last_sample_age_ns", _u64),
        ("proc_p50_ns", _u64),
        ("proc_p99_ns", _u64),
        ("proc_max_ns", _u64),
        ("input_rate_hz", _f64),
        ("wec_id", _u32),
        ("filter_kind", _u32),
        ("flags", _u32),  # STATUS_* bits
        ("wait_mode", _u32),  # WAIT_MODE_*
    ]

    @staticmethod
    def type_name() -> str:
        return "wec::EstimatorStatus.v1"


PAYLOADS = (SensorSample, Estimate, PlantTruth, EstimatorStatus)

# SensorSample.flags
SENSOR_Z_VALID = 0x1
SENSOR_F_EM_VALID = 0x2
# Estimate.flags
ESTIMATE_CONVERGING = 0x01
ESTIMATE_GAP_FILLED = 0x02
ESTIMATE_SAMPLE_REJECTED = 0x04
ESTIMATE_UPDATE_GATED = 0x08
ESTIMATE_FILTER_RESET = 0x10
ESTIMATE_STALE_INPUT = 0x20
# EstimatorStatus.flags
STATUS_STALE_INPUT = 0x1
STATUS_CONVERGING = 0x2
STATUS_RT_DEGRADED = 0x4
STATUS_SHUTTING_DOWN = 0x8
# filter_kind
FILTER_KIND_EKF = 1
FILTER_KIND_KF = 2
FILTER_KINDS = {"ekf": FILTER_KIND_EKF, "kf": FILTER_KIND_KF}
# EstimatorStatus.wait_mode
WAIT_MODE_EVENT = 1
WAIT_MODE_BUSY_POLL = 2
WAIT_MODE_PREDICTIVE = 3

# The default --prefix of the project's binaries (iceoryx2 config global.prefix).
DEFAULT_PREFIX = "wec_"
# The event id publishers notify after every sample.
EVENT_ID_SAMPLE = 0

# QoS our processes request (wec-transport TopicSpec). A client that may create a service must
# create it with at least these values (safe overflow: equal), or our processes cannot open it.
STREAM_QOS = dict(
    max_publishers=2,
    max_subscribers=16,
    max_nodes=32,
    subscriber_max_buffer_size=4096,
    subscriber_max_borrowed_samples=2,
    history_size=0,
    enable_safe_overflow=True,
)
HEARTBEAT_QOS = dict(STREAM_QOS, subscriber_max_buffer_size=64)


def sensors_service(wec_id: int) -> str:
    return f"wec/{wec_id}/sensors"


def truth_service(wec_id: int) -> str:
    return f"wec/{wec_id}/truth"


def estimate_service(wec_id: int, kind: str) -> str:
    if kind not in FILTER_KINDS:
        raise ValueError(f"unknown filter kind {kind!r}: must be 'ekf' or 'kf'")
    return f"wec/{wec_id}/estimate/{kind}"


def status_service(wec_id: int, kind: str) -> str:
    if kind not in FILTER_KINDS:
        raise ValueError(f"unknown filter kind {kind!r}: must be 'ekf' or 'kf'")
    return f"wec/{wec_id}/status/{kind}"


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
    recorders, and parse back to the same bits.
    """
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


def _split(text: str):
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


def _shortest_digits(x: float):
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
        exact_point = len(exact.digits) + exact.exponent
        up = str(int(exact_digits[:n]) + 1)
        # exponent of the candidate: its n digits end one place above the exact last digit
        candidate = f"{sign}{up}e{exact_point - n}"
        if float(candidate) == x:
            return _split(candidate)
    return sign, digits, point


def layout() -> str:
    """Every payload's size, alignment, type name and field offsets, one line each (for the
    layout test: ``python -c 'import wec_messages; print(wec_messages.layout())'``)."""
    lines = []
    for t in PAYLOADS:
        lines.append(f"type {t.__name__} {ctypes.sizeof(t)} {ctypes.alignment(t)} {t.type_name()}")
        for name, ctype in t._fields_:
            kind = {_u64: "u64", _u32: "u32", _f64: "f64"}.get(ctype, ctype.__name__)
            lines.append(
                f"field {t.__name__}.{name} {getattr(t, name).offset} {getattr(t, name).size} {kind}"
            )
    return "\n".join(lines)
