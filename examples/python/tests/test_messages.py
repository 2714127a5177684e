"""The package's wire contract without a daemon: layouts against messages/README.md, the numpy
dtypes bit for bit, the CSV helpers, the argument checks."""

from __future__ import annotations

import ctypes
import math
import re
import struct
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest

import wec_client
from wec_client import (
    DTYPES,
    ESTIMATE_DTYPE,
    PAYLOADS,
    SENSOR_F_EM_VALID,
    SENSOR_Z_VALID,
    Deployment,
    Estimate,
    EstimateCsvWriter,
    SensorSample,
    estimate_csv_row,
    rust_f64,
    t_s_text,
    to_array,
    to_struct,
)

PACKAGE_DIR = Path(__file__).resolve().parent.parent  # examples/python
REPO = PACKAGE_DIR.parent.parent

MESSAGES_README = REPO / "messages" / "README.md"


def readme_layouts() -> Dict[str, Tuple[str, int, int, List[Tuple[int, int, str, str]]]]:
    """``messages/README.md``'s payload tables: name -> (type name, size, alignment,
    [(offset, size, type, field)])."""
    if not MESSAGES_README.exists():
        pytest.skip(f"{MESSAGES_README} not found (the package outside its repository)")
    layouts: Dict[str, Tuple[str, int, int, List[Tuple[int, int, str, str]]]] = {}
    current = None
    for line in MESSAGES_README.read_text().splitlines():
        m = re.match(r"### `(\w+)` — type name `([^`]+)`, size (\d+), alignment (\d+)", line)
        if m:
            current = m.group(1)
            layouts[current] = (m.group(2), int(m.group(3)), int(m.group(4)), [])
            continue
        if line.startswith("#"):
            current = None
            continue
        m = re.match(r"\|\s*(\d+)\s*\|\s*(\d+)\s*\|\s*`([\w\[\]]+)`\s*\|\s*`(\w+)`\s*\|", line)
        if current and m:
            layouts[current][3].append((int(m.group(1)), int(m.group(2)), m.group(3), m.group(4)))
    return layouts


def test_structures_and_dtypes_have_the_layout_of_messages_readme() -> None:
    layouts = readme_layouts()
    assert set(layouts) == {t.__name__ for t in PAYLOADS}, layouts.keys()
    kinds = {ctypes.c_uint64: "u64", ctypes.c_uint32: "u32", ctypes.c_double: "f64"}

    def kind(c: object) -> str:
        return f"{kinds[c._type_]}[{c._length_}]" if hasattr(c, "_length_") else kinds[c]

    for t in PAYLOADS:
        type_name, size, align, fields = layouts[t.__name__]
        assert (t.type_name(), ctypes.sizeof(t), ctypes.alignment(t)) == (type_name, size, align)
        ours = [(getattr(t, n).offset, getattr(t, n).size, kind(c), n) for n, c in t._fields_]
        assert ours == fields, t.__name__
        dtype = DTYPES[t]
        assert dtype.itemsize == size
        assert [(dtype.fields[f][1], dtype.fields[f][0].itemsize, f) for f in dtype.names] == [
            (o, s, f) for o, s, _, f in fields
        ]
        for o, s, k, f in fields:
            base, _, length = k.partition("[")
            want = np.dtype({"u64": "<u8", "u32": "<u4", "f64": "<f8"}[base])
            if length:
                want = np.dtype((want, (int(length.rstrip("]")),)))
            assert dtype.fields[f][0] == want
    assert ESTIMATE_DTYPE is DTYPES[Estimate] or ESTIMATE_DTYPE == DTYPES[Estimate]
    assert ESTIMATE_DTYPE.fields["f_ex_n"][1] == 40 and ESTIMATE_DTYPE.itemsize == 120


AWKWARD = [
    0.0,
    -0.0,
    1e-7,
    5e-324,
    2.2250738585072014e-308,
    1e300,
    -1.7976931348623157e308,
    math.inf,
    -math.inf,
    struct.unpack("<d", struct.pack("<Q", 0x7FF8_0000_DEAD_BEEF))[0],  # a NaN with payload bits
    struct.unpack("<d", struct.pack("<Q", 0xFFF0_0000_0000_0001))[0],  # a negative signalling NaN
    math.pi,
    868659195914301.25,
]


def awkward_estimate(k: int) -> Estimate:
    f = lambda i: AWKWARD[(k + i) % len(AWKWARD)]  # noqa: E731
    return Estimate(
        seq=2**64 - 1 - k,
        sample_time_ns=k * 1_000_003,
        sensor_send_time_ns=2**63 + k,
        receive_time_ns=1,
        send_time_ns=2**64 - 2,
        f_ex_n=f(0),
        v_mps=f(1),
        z_m=f(2),
        var_f_ex_n2=f(3),
        var_v_m2ps2=f(4),
        var_z_m2=f(5),
        innovation_m=f(6),
        nis=f(7),
        wec_id=2**32 - 1,
        filter_kind=2,
        flags=0x3F,
        _reserved=0xDEADBEEF,
    )


def test_estimate_dtype_round_trips_a_struct_bit_for_bit() -> None:
    for k in range(len(AWKWARD)):
        est = awkward_estimate(k)
        raw = bytes(est)
        rec = np.frombuffer(raw, dtype=ESTIMATE_DTYPE)
        assert rec.tobytes() == raw
        for name, _ in Estimate._fields_:
            a, b = getattr(est, name), rec[0][name]
            if isinstance(a, float):
                assert struct.pack("<d", a) == struct.pack("<d", float(b)), name
            else:
                assert a == int(b), name
        back = to_struct(rec[0])
        assert isinstance(back, Estimate) and bytes(back) == raw
    many = [awkward_estimate(k) for k in range(50)]
    arr = to_array(many)
    assert arr.dtype == ESTIMATE_DTYPE and arr.shape == (50,)
    assert arr.tobytes() == b"".join(bytes(e) for e in many)
    assert [bytes(to_struct(r)) for r in arr] == [bytes(e) for e in many]
    assert (arr["seq"] == np.array([e.seq for e in many], dtype=np.uint64)).all()
    with pytest.raises(TypeError):
        to_array([SensorSample()])
    with pytest.raises(TypeError):
        to_struct(arr[:2])


def test_csv_helpers_format_like_rust() -> None:
    assert [t_s_text(n) for n in (0, 9_000_000, 1_500_000_000, 1, 10**9 * 3600)] == [
        "0",
        "0.009",
        "1.5",
        "0.000000001",
        "3600",
    ]
    cases = [  # a list: 0.0 and -0.0 are equal dict keys
        (0.0, "0"),
        (-0.0, "-0"),
        (1.0, "1"),
        (1e-7, "0.0000001"),
        (1e21, "1000000000000000000000"),
        (math.nan, "NaN"),
        (math.inf, "inf"),
        (-math.inf, "-inf"),
        (0.30000000000000004, "0.30000000000000004"),
        (868659195914301.25, "868659195914301.3"),  # a tie: Rust rounds half up, repr half even
    ]
    for x, text in cases:
        assert rust_f64(x) == text, x
        assert rust_f64(np.float64(x)) == text, x
    est = awkward_estimate(3)
    row = estimate_csv_row(est)
    assert row == estimate_csv_row(to_array([est])[0])
    assert row.split(",")[-2:] == [str(est.flags), str(est.seq)]


def test_csv_writer_writes_structs_and_arrays_alike(tmp_path: Path) -> None:
    ests = [awkward_estimate(k) for k in range(20)]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    with EstimateCsvWriter(a) as w:
        for e in ests:
            w.write(e)
    assert wec_client.write_estimates_csv(b, to_array(ests)) == 20
    assert a.read_text() == b.read_text()
    lines = a.read_text().splitlines()
    assert lines[0] == "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq" and len(lines) == 21


def test_sensor_flags_follow_finiteness() -> None:
    assert wec_client.sensor_flags(0.1, -3.0) == SENSOR_Z_VALID | SENSOR_F_EM_VALID
    assert wec_client.sensor_flags(math.nan, 1.0) == SENSOR_F_EM_VALID
    assert wec_client.sensor_flags(1.0, math.inf) == SENSOR_Z_VALID
    assert wec_client.sensor_flags(-math.inf, math.nan) == 0


@pytest.mark.parametrize("bad", ["", "a/b", ".", "..", "wec prefix", "wéc_", "x" * 101, None, 3])
def test_a_bad_prefix_is_a_value_error_naming_the_rule(bad: object) -> None:
    with pytest.raises(ValueError, match="deployment prefix is 1 to 100 characters") as e:
        Deployment(bad)  # type: ignore[arg-type]
    assert "prefix" in str(e.value)


def test_service_names_and_bad_names() -> None:
    assert wec_client.estimate_service(3, "kf") == "wec/3/estimate/kf"
    assert wec_client.status_service(0, "ekf") == "wec/0/status/ekf"
    assert wec_client.sensors_service(2) == "wec/2/sensors"
    with pytest.raises(ValueError, match="unknown filter 'ukf': must be 'ekf' or 'kf'"):
        wec_client.estimate_service(0, "ukf")
    for bad in (-1, 2**32, "0", 1.0, True):
        with pytest.raises(ValueError, match="invalid WEC id"):
            wec_client.sensors_service(bad)  # type: ignore[arg-type]


def test_wec_messages_is_a_thin_re_export() -> None:
    import wec_messages

    assert Path(wec_messages.__file__).resolve().parent == PACKAGE_DIR
    assert wec_messages.Estimate is wec_client.Estimate
    assert wec_messages.STREAM_QOS is wec_client.STREAM_QOS
    assert wec_messages.rust_f64 is wec_client.rust_f64
    assert wec_messages.layout() == wec_client.messages.layout()
