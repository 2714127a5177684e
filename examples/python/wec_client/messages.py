"""The wire contract of the WEC estimation service, for Python clients (ctypes).

The one place in Python for the payload structures, their iceoryx2 type names, sizes and
alignments, the flag bits, filter kinds, service names and QoS. It mirrors
``messages/src/lib.rs`` (crate ``wec-messages``, the source of truth) and
``messages/include/wec_messages.h``; ``messages/README.md`` documents every field.

iceoryx2 identifies a payload by its type name, size and alignment: each structure's
``type_name()`` is the Rust ``#[type_name]``, and the bindings take size and alignment from
ctypes. ``tests/tests/python_client.rs`` checks every size, alignment, field offset and constant
below against the Rust types.

This module needs only the standard library.
"""

from __future__ import annotations

import ctypes
import math
import re
from typing import Any, Dict, List, Tuple, Type, Union

__all__ = [
    "SensorSample",
    "Estimate",
    "PlantTruth",
    "EstimatorStatus",
    "PtoCommand",
    "ExcitationForecast",
    "FORECAST_MAX_HORIZONS",
    "PAYLOADS",
    "Payload",
    "SENSOR_Z_VALID",
    "SENSOR_F_EM_VALID",
    "ESTIMATE_CONVERGING",
    "ESTIMATE_GAP_FILLED",
    "ESTIMATE_SAMPLE_REJECTED",
    "ESTIMATE_UPDATE_GATED",
    "ESTIMATE_FILTER_RESET",
    "ESTIMATE_STALE_INPUT",
    "STATUS_STALE_INPUT",
    "STATUS_CONVERGING",
    "STATUS_RT_DEGRADED",
    "STATUS_SHUTTING_DOWN",
    "TRUTH_PTO_ACTIVE",
    "TRUTH_PTO_FALLBACK",
    "TRUTH_PTO_SATURATED",
    "TRUTH_COMMAND_REJECTED",
    "TRUTH_COMMAND_CLAMPED",
    "TRUTH_END_STOP",
    "FILTER_KIND_EKF",
    "FILTER_KIND_KF",
    "FILTER_KINDS",
    "WAIT_MODE_EVENT",
    "WAIT_MODE_BUSY_POLL",
    "WAIT_MODE_PREDICTIVE",
    "DEFAULT_PREFIX",
    "PREFIX_RULE",
    "EVENT_ID_SAMPLE",
    "ICEORYX2_VERSION",
    "STREAM_QOS",
    "HEARTBEAT_QOS",
    "BATCH_QOS",
    "TICK_QOS",
    "SENSORS_TICK_SERVICE",
    "ESTIMATES_TICK_SERVICE",
    "FARM_SENSORS_SERVICE",
    "farm_estimate_service",
    "sensor_flags",
    "filter_kind",
    "check_prefix",
    "check_wec_id",
    "sensors_service",
    "truth_service",
    "estimate_service",
    "status_service",
    "pto_command_service",
    "forecast_service",
    "type_name_of",
    "fields_of",
    "layout",
]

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
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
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
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
        return "wec::Estimate.v1"


class PlantTruth(ctypes.Structure):
    """The plant's ground truth (simulation only), on ``wec/{id}/truth``. 80 bytes, alignment 8.

    ``flags`` carries the power take-off's state (``TRUTH_*`` bits)."""

    _fields_ = [
        ("seq", _u64),
        ("sample_time_ns", _u64),
        ("send_time_ns", _u64),
        ("eta_m", _f64),  # m, wave surface elevation
        ("f_ex_n", _f64),  # N, true excitation force
        ("z_m", _f64),
        ("v_mps", _f64),
        ("f_em_n", _f64),
        ("power_w", _f64),  # W, electrical power (load, or converter after copper loss)
        ("wec_id", _u32),
        ("flags", _u32),  # TRUTH_* bits
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
        return "wec::PlantTruth.v2"


class EstimatorStatus(ctypes.Structure):
    """Estimator heartbeat (1 Hz), on ``wec/{id}/status/{ekf,kf}``. 152 bytes, alignment 8.

    ``sample_period_ns`` is the sensor period the deployment's filters are made for: the rate a
    sensor publisher must send at."""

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
        ("sample_period_ns", _u64),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
        return "wec::EstimatorStatus.v2"


class PtoCommand(ctypes.Structure):
    """A command to a WEC's active power take-off, on ``wec/{id}/pto/command``. 64 bytes,
    alignment 8. The converter's force reference is ``force_n - damping_n_s_per_m * v -
    stiffness_n_per_m * z`` (its own v and z), limited to its force limit."""

    _fields_ = [
        ("seq", _u64),  # +1 per command of this controller
        ("source_seq", _u64),  # seq of the sensor sample (estimate) it was computed from
        ("sensor_send_time_ns", _u64),  # that sample's send_time_ns, passed on
        ("send_time_ns", _u64),  # CLOCK_MONOTONIC at the controller's send
        ("force_n", _f64),  # N, force feed-forward (positive up)
        ("damping_n_s_per_m", _f64),  # >= 0, on the converter's own velocity
        ("stiffness_n_per_m", _f64),  # on the converter's own position
        ("wec_id", _u32),
        ("_reserved", _u32),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
        return "wec::PtoCommand.v1"


#: Most horizons an :class:`ExcitationForecast` carries.
FORECAST_MAX_HORIZONS = 64


class ExcitationForecast(ctypes.Structure):
    """f_ex of one WEC predicted by one filter's excitation model at the horizons
    ``j * horizon_step_s``, ``j < horizon_count``, from the sample ``seq`` on, with the variance
    of each; on ``wec/{id}/forecast/{ekf|kf}``. 1080 bytes, alignment 8. Entries from
    ``horizon_count`` on are 0."""

    _fields_ = [
        ("seq", _u64),  # seq of the sensor sample it starts from
        ("sample_time_ns", _u64),  # that sample's instant: horizon 0
        ("sensor_send_time_ns", _u64),  # that sample's send_time_ns
        ("send_time_ns", _u64),  # CLOCK_MONOTONIC at the estimator's send
        ("horizon_step_s", _f64),  # s, spacing of the horizons
        ("f_ex_n", _f64 * FORECAST_MAX_HORIZONS),  # N, predicted f_ex per horizon
        ("var_f_ex_n2", _f64 * FORECAST_MAX_HORIZONS),  # N^2, variance per horizon
        ("wec_id", _u32),
        ("filter_kind", _u32),  # FILTER_KIND_*
        ("horizon_count", _u32),  # horizons filled, 1..=64
        ("flags", _u32),  # the estimate's ESTIMATE_* bits
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name (the Rust ``#[type_name]``)."""
        return "wec::ExcitationForecast.v1"

    def horizons(self) -> List[Tuple[float, float, float]]:
        """``(horizon s, f_ex N, variance N^2)`` of the filled horizons (at most
        ``FORECAST_MAX_HORIZONS``, whatever ``horizon_count`` says)."""
        n = min(int(self.horizon_count), FORECAST_MAX_HORIZONS)
        return [(j * self.horizon_step_s, self.f_ex_n[j], self.var_f_ex_n2[j]) for j in range(n)]


#: Every payload of the wire contract.
PAYLOADS: Tuple[Type[ctypes.Structure], ...] = (
    SensorSample,
    Estimate,
    PlantTruth,
    EstimatorStatus,
    PtoCommand,
    ExcitationForecast,
)
#: Any of the payload structures.
Payload = Union[SensorSample, Estimate, PlantTruth, EstimatorStatus, PtoCommand, ExcitationForecast]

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
# PlantTruth.flags
TRUTH_PTO_ACTIVE = 0x01
TRUTH_PTO_FALLBACK = 0x02
TRUTH_PTO_SATURATED = 0x04
TRUTH_COMMAND_REJECTED = 0x08
TRUTH_COMMAND_CLAMPED = 0x10
TRUTH_END_STOP = 0x20
# filter_kind
FILTER_KIND_EKF = 1
FILTER_KIND_KF = 2
#: Filter names as they appear in service names, and their ``filter_kind`` values.
FILTER_KINDS: Dict[str, int] = {"ekf": FILTER_KIND_EKF, "kf": FILTER_KIND_KF}
# EstimatorStatus.wait_mode
WAIT_MODE_EVENT = 1
WAIT_MODE_BUSY_POLL = 2
WAIT_MODE_PREDICTIVE = 3

#: The default ``--prefix`` of the project's binaries (iceoryx2 config ``global.prefix``).
DEFAULT_PREFIX = "wec_"
#: What a deployment prefix may be (checked by :func:`check_prefix`).
PREFIX_RULE = (
    "a deployment prefix is 1 to 100 characters, each an ASCII letter, digit, '_', '-' or '.', "
    "and not '.' or '..' (it starts the name of every file iceoryx2 creates; use the --prefix "
    f"of the wec-* binaries, {DEFAULT_PREFIX!r} by default)"
)
_PREFIX_RE = re.compile(r"[A-Za-z0-9_.\-]{1,100}")
#: The event id publishers notify after every sample.
EVENT_ID_SAMPLE = 0
#: The iceoryx2 version of the Rust side (workspace Cargo.toml: ``iceoryx2 = "=0.10.0"``).
#: Processes of different iceoryx2 versions cannot open each other's services.
ICEORYX2_VERSION = "0.10.0"

#: QoS our processes request for sample-rate topics (wec-transport ``TopicSpec::STREAM``). A
#: client that may create a service must create it with at least these values (safe overflow:
#: equal), or our processes cannot open it.
STREAM_QOS: Dict[str, Union[int, bool]] = dict(
    max_publishers=2,
    max_subscribers=16,
    max_nodes=32,
    subscriber_max_buffer_size=4096,
    subscriber_max_borrowed_samples=2,
    history_size=0,
    enable_safe_overflow=True,
)
#: QoS of the heartbeat topics (``TopicSpec::HEARTBEAT``): a 64-sample queue.
HEARTBEAT_QOS: Dict[str, Union[int, bool]] = dict(STREAM_QOS, subscriber_max_buffer_size=64)
#: QoS of the farm batch services (wec-transport ``BATCH_QOS``; messages/README.md, "Farm
#: batches"): a sample is a whole period of a farm (a slice, one element per WEC), so a queue of
#: 256 holds 256 periods; safe overflow loses the oldest batch, whole. Create or open with at
#: least these values.
BATCH_QOS: Dict[str, Union[int, bool]] = dict(
    max_publishers=16,
    max_subscribers=4,
    max_nodes=32,
    subscriber_max_buffer_size=256,
    subscriber_max_borrowed_samples=2,
    history_size=0,
    enable_safe_overflow=True,
)
#: Settings of the tick event services (wec-transport ``TICK_MAX_NOTIFIERS`` /
#: ``TICK_MAX_LISTENERS`` / ``TICK_MAX_NODES``; messages/README.md, "Ticks").
TICK_QOS: Dict[str, int] = dict(max_notifiers=256, max_listeners=64, max_nodes=512)

#: The sensors' tick (an event service, no payload): a publisher of many WECs' sensors, and
#: every publisher of a farm batch, notifies it once per period after its last send.
SENSORS_TICK_SERVICE = "wec/tick/sensors"
#: The estimates' tick: the estimator daemon notifies it once per pass (per thread), after the
#: last estimate of the pass (and its estimate batches) is sent.
ESTIMATES_TICK_SERVICE = "wec/tick/estimates"
#: The farm's sensor batches: payload a slice of :class:`SensorSample` (one per WEC, each naming
#: its ``wec_id``), one sample per period and publisher, then :data:`SENSORS_TICK_SERVICE` is
#: notified. No event service of its own. Read by ``wec-estimator --wake farm``.
FARM_SENSORS_SERVICE = "wec/farm/sensors"


def sensor_flags(z_m: float, f_em_n: float) -> int:
    """The ``SensorSample.flags`` of a measurement: a value's valid bit is set iff it is finite
    (``SENSOR_Z_VALID`` for ``z_m``, ``SENSOR_F_EM_VALID`` for ``f_em_n``)."""
    flags = 0
    if math.isfinite(z_m):
        flags |= SENSOR_Z_VALID
    if math.isfinite(f_em_n):
        flags |= SENSOR_F_EM_VALID
    return flags


def filter_kind(name: str) -> int:
    """The ``filter_kind`` value of a filter name (``"ekf"`` -> 1, ``"kf"`` -> 2).

    Raises ``ValueError`` for any other name."""
    try:
        return FILTER_KINDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown filter {name!r}: must be 'ekf' or 'kf'") from None


def check_prefix(prefix: str) -> str:
    """Returns ``prefix`` if it is a valid deployment prefix, else raises ``ValueError`` stating
    :data:`PREFIX_RULE`."""
    if not isinstance(prefix, str):
        raise ValueError(f"invalid prefix {prefix!r}: not a string; {PREFIX_RULE}")
    if not _PREFIX_RE.fullmatch(prefix) or prefix in (".", ".."):
        raise ValueError(f"invalid prefix {prefix!r}: {PREFIX_RULE}")
    return prefix


def check_wec_id(wec_id: int) -> int:
    """Returns ``wec_id`` if it is a WEC id (an integer in 0..=2**32-1), else raises
    ``ValueError``."""
    if isinstance(wec_id, bool) or not isinstance(wec_id, int) or not 0 <= wec_id < 2**32:
        raise ValueError(f"invalid WEC id {wec_id!r}: must be an integer in 0..=4294967295 (u32)")
    return wec_id


def sensors_service(wec_id: int) -> str:
    """``wec/{id}/sensors``: the sensor samples of WEC ``wec_id``."""
    return f"wec/{check_wec_id(wec_id)}/sensors"


def truth_service(wec_id: int) -> str:
    """``wec/{id}/truth``: the simulated plant's ground truth of WEC ``wec_id``."""
    return f"wec/{check_wec_id(wec_id)}/truth"


def estimate_service(wec_id: int, kind: str) -> str:
    """``wec/{id}/estimate/{kind}``: the estimates of WEC ``wec_id`` by filter ``kind``
    (``"ekf"`` or ``"kf"``; anything else raises ``ValueError``)."""
    filter_kind(kind)
    return f"wec/{check_wec_id(wec_id)}/estimate/{kind}"


def status_service(wec_id: int, kind: str) -> str:
    """``wec/{id}/status/{kind}``: the 1 Hz heartbeat of filter ``kind`` for WEC ``wec_id``."""
    filter_kind(kind)
    return f"wec/{check_wec_id(wec_id)}/status/{kind}"


def forecast_service(wec_id: int, kind: str) -> str:
    """``wec/{id}/forecast/{kind}``: the f_ex forecasts of filter ``kind`` for WEC ``wec_id``
    (heartbeat QoS)."""
    filter_kind(kind)
    return f"wec/{check_wec_id(wec_id)}/forecast/{kind}"


def pto_command_service(wec_id: int) -> str:
    """``wec/{id}/pto/command``: the power take-off commands of WEC ``wec_id``."""
    return f"wec/{check_wec_id(wec_id)}/pto/command"


def farm_estimate_service(kind: str) -> str:
    """``wec/farm/estimate/{kind}``: the estimate batches of filter ``kind`` of a farm daemon
    (``daemon.wake = "farm"``): payload a slice of :class:`Estimate`, one sample per sensor batch
    and daemon thread, then :data:`ESTIMATES_TICK_SERVICE` is notified. No event service of its
    own."""
    filter_kind(kind)
    return f"wec/farm/estimate/{kind}"


def type_name_of(payload: Type[ctypes.Structure]) -> str:
    """The iceoryx2 type name of a payload structure (its ``type_name()``, e.g.
    ``"wec::Estimate.v1"``)."""
    return str(getattr(payload, "type_name")())


def fields_of(payload: Type[ctypes.Structure]) -> List[Tuple[str, Any]]:
    """``(name, ctypes type)`` of every field of a payload structure, in layout order."""
    return [(f[0], f[1]) for f in payload._fields_]


def _wire_kind(ctype: Any) -> str:
    """A field's type as messages/README.md writes it: ``u64``, ``u32``, ``f64``, ``f64[64]``."""
    names = {_u64: "u64", _u32: "u32", _f64: "f64"}
    if hasattr(ctype, "_length_"):
        return f"{names[ctype._type_]}[{ctype._length_}]"
    return names.get(ctype, ctype.__name__)


def layout() -> str:
    """Every payload's size, alignment, type name and field offsets, one line each (for the
    layout test: ``python -c 'import wec_client.messages as m; print(m.layout())'``)."""
    lines = []
    for t in PAYLOADS:
        lines.append(f"type {t.__name__} {ctypes.sizeof(t)} {ctypes.alignment(t)} {type_name_of(t)}")
        for name, ctype in fields_of(t):
            kind = _wire_kind(ctype)
            lines.append(
                f"field {t.__name__}.{name} {getattr(t, name).offset} {getattr(t, name).size} {kind}"
            )
    return "\n".join(lines)
