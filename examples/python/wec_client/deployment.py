"""A WEC deployment seen from Python: subscribe to estimates and heartbeats, publish sensors.

A deployment is every ``wec-*`` process started with the same ``--prefix`` (iceoryx2's
``global.prefix``, ``"wec_"`` by default). :class:`Deployment` opens one iceoryx2 node in it;
its topics are opened the way the Rust side opens them (``wec-transport``'s ``TopicPublisher`` /
``TopicSubscriber``): a publish-subscribe service and an event service of the same name, both
``open_or_create`` with the QoS of ``TopicSpec``, so a Python process may start before or after
the estimator.

    with Deployment("wec_") as deployment:
        for est in deployment.estimates(wec=0, filter="ekf", timeout=5.0):
            print(est.seq, est.f_ex_n, est.v_mps)
"""

from __future__ import annotations

import collections
import ctypes
import importlib.metadata
import math
import time
import warnings
import weakref
from types import TracebackType
from typing import Any, Callable, Deque, Dict, Generic, Iterator, List, Optional, Sequence, Tuple, Type, TypeVar, Union

import iceoryx2 as iox2
import numpy as np

from .arrays import DTYPES, SENSOR_SAMPLE_DTYPE
from .messages import (
    BATCH_QOS,
    DEFAULT_PREFIX,
    ESTIMATES_TICK_SERVICE,
    FARM_SENSORS_SERVICE,
    HEARTBEAT_QOS,
    ICEORYX2_VERSION,
    SENSOR_F_EM_VALID,
    SENSOR_Z_VALID,
    SENSORS_TICK_SERVICE,
    STREAM_QOS,
    TICK_QOS,
    Estimate,
    EstimatorStatus,
    ExcitationForecast,
    PlantTruth,
    SensorSample,
    check_prefix,
    check_wec_id,
    estimate_service,
    farm_estimate_service,
    forecast_service,
    sensor_flags,
    sensors_service,
    status_service,
    truth_service,
    type_name_of,
)

__all__ = [
    "WAIT_SLICE_S",
    "monotonic_ns",
    "WecClientError",
    "ServiceOpenError",
    "WecTimeoutError",
    "Deployment",
    "Stream",
    "SensorPublisher",
    "FarmStream",
    "FarmSensorPublisher",
]

#: The longest single sleep in iceoryx2 (seconds): bounds the reaction to Ctrl-C, to a signal
#: handler's stop request and to a timeout.
WAIT_SLICE_S = 0.1

T = TypeVar("T", bound=ctypes.Structure)

_U64_MAX = 2**64 - 1


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` in ns: the clock of every ``*_send_time_ns`` / ``receive_time_ns``
    field, the same in every process of the machine. End-to-end latency of an estimate is
    ``monotonic_ns() - est.sensor_send_time_ns`` at its receipt."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class WecClientError(Exception):
    """Base class of this package's errors (besides ``ValueError`` for bad arguments)."""


class ServiceOpenError(WecClientError, RuntimeError):
    """A node, service or port could not be opened; the message says which and the likely
    cause (a payload type or QoS that differs from the one the service was created with, an
    iceoryx2 version that differs from the Rust side's, ...). The iceoryx2 exception is the
    ``__cause__``."""


class WecTimeoutError(WecClientError, TimeoutError):
    """Nothing arrived on a topic within the timeout. A ``TimeoutError``; the message names the
    service, the prefix and what to check.

    Attributes: ``service`` (the service name), ``prefix`` (the deployment prefix),
    ``timeout_s`` (the timeout), ``received`` (items received before it, on this call).
    """

    def __init__(self, message: str, service: str, prefix: str, timeout_s: float, received: int = 0):
        super().__init__(message)
        self.service = service
        self.prefix = prefix
        self.timeout_s = timeout_s
        self.received = received


def _check_timeout(timeout: Optional[float], what: str = "timeout") -> Optional[float]:
    if timeout is None:
        return None
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout >= 0:
        raise ValueError(f"invalid {what} {timeout!r}: must be None or a number of seconds >= 0")
    if math.isinf(timeout):
        return None
    return float(timeout)


def _sliced_wait(
    ready: Callable[[], bool],
    is_open: Callable[[], bool],
    sleep: Callable[[float], None],
    timeout: Optional[float],
) -> bool:
    """Until ``ready()``: sleeps with ``sleep`` in slices of at most :data:`WAIT_SLICE_S`
    (so Ctrl-C and a stop request are seen), ``timeout`` seconds at the most (``None``:
    forever). Whether it became ready; False at the deadline or once ``is_open()`` is false."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        if ready():
            return True
        if not is_open():
            return False
        slice_s = WAIT_SLICE_S
        if deadline is not None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            slice_s = min(slice_s, remaining)
        sleep(slice_s)


def _check_u64(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= _U64_MAX:
        raise ValueError(f"invalid {name} {value!r}: must be an integer in 0..=2**64-1 (u64)")
    return value


def _open_hint(text: str) -> str:
    """The likely cause of an iceoryx2 open failure, from its text."""
    if "IncompatibleTypes" in text:
        return (
            "the service's payload type (type name, size, alignment) differs from this one: is "
            "the other side built from the same messages/ (same .vN type names)?"
        )
    if "DoesNotSupport" in text or "Incompatible" in text:
        return "the existing service was created with a smaller or different QoS (messages/README.md)"
    if "ExceedsMaxNumberOf" in text or "ExceedsMaxSupported" in text:
        return "the service has as many ports or nodes as its QoS allows"
    if "InsufficientPermissions" in text:
        return "another user created the service's files (/dev/shm, /tmp/iceoryx2)"
    return f"is the installed iceoryx2 package {ICEORYX2_VERSION}, as on the Rust side?"


def _installed_iceoryx2() -> str:
    try:
        return importlib.metadata.version("iceoryx2")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


class Deployment:
    """An iceoryx2 node in the deployment with prefix ``prefix`` (the ``--prefix`` of the
    ``wec-*`` binaries). A context manager: leaving the ``with`` block closes every stream and
    publisher it opened, then the node.

    iceoryx2's own signal handling is disabled (as in our Rust processes): Ctrl-C raises
    ``KeyboardInterrupt`` as usual (within :data:`WAIT_SLICE_S` of a wait), and handlers
    installed with Python's ``signal`` module run.

    Raises ``ValueError`` if ``prefix`` breaks :data:`~wec_client.messages.PREFIX_RULE`, and
    :class:`ServiceOpenError` if iceoryx2 cannot create the node. Warns (``RuntimeWarning``) if
    the installed iceoryx2 is not the Rust side's version.

    With ``cleanup_dead_nodes`` (default), the resources left behind by crashed processes of
    this deployment are removed first, so their services can be opened again.
    """

    def __init__(
        self,
        prefix: str = DEFAULT_PREFIX,
        *,
        node_name: str = "wec_py_client",
        cleanup_dead_nodes: bool = True,
    ) -> None:
        check_prefix(prefix)
        self.prefix: str = prefix
        #: The installed iceoryx2 package's version.
        self.iceoryx2_version: str = _installed_iceoryx2()
        if self.iceoryx2_version != ICEORYX2_VERSION:
            warnings.warn(
                f"iceoryx2 {self.iceoryx2_version} installed, the WEC services use "
                f"{ICEORYX2_VERSION}: processes of different iceoryx2 versions cannot open each "
                f"other's services (pip install iceoryx2=={ICEORYX2_VERSION})",
                RuntimeWarning,
                stacklevel=2,
            )
        try:
            node_name_obj = iox2.NodeName.new(node_name)
        except Exception as e:
            raise ValueError(f"invalid node name {node_name!r}: {e}") from None
        # iceoryx2's built-in defaults, as our Rust processes use (not an iceoryx2.toml found in
        # the working directory), with the deployment prefix.
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
        try:
            self._node: Any = (
                iox2.NodeBuilder.new()
                .name(node_name_obj)
                .config(config)
                .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                .create(iox2.ServiceType.Ipc)
            )
        except Exception as e:
            raise ServiceOpenError(
                f"cannot create iceoryx2 node {node_name!r} in deployment {prefix!r}: "
                f"{type(e).__name__}: {e} ({_open_hint(str(e))})"
            ) from e
        if cleanup_dead_nodes:
            try:
                self._node.try_cleanup_dead_nodes()
            except Exception as e:  # not fatal: only stale resources of crashed processes stay
                warnings.warn(f"cannot clean up dead iceoryx2 nodes of {prefix!r}: {e}", RuntimeWarning)
        self._ports: "weakref.WeakSet[Union[Stream[Any], SensorPublisher, FarmStream, FarmSensorPublisher]]" = (
            weakref.WeakSet()
        )

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._node is None

    def close(self) -> None:
        """Closes every stream and publisher opened here, then the node (idempotent)."""
        for port in list(self._ports):
            port.close()
        self._ports.clear()
        self._node = None

    def __enter__(self) -> "Deployment":
        return self

    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"Deployment(prefix={self.prefix!r}, {state})"

    # -- topics ----------------------------------------------------------------------------

    def estimates(
        self, wec: int = 0, filter: str = "ekf", timeout: Optional[float] = None
    ) -> "Stream[Estimate]":
        """Subscribes to ``wec/{wec}/estimate/{filter}`` now and returns the stream: iterate it
        for the :class:`~wec_client.messages.Estimate` structures published from now on (history 0),
        one per sensor sample, each a copy out of shared memory (the sample is released at
        once).

        ``timeout`` (seconds, default ``None``: wait forever) is the longest wait for the next
        estimate: when it passes without one, the iteration raises :class:`WecTimeoutError` (a
        ``TimeoutError``) naming the service and what to check. ``filter`` is ``"ekf"`` or
        ``"kf"``; anything else raises ``ValueError``, as does a WEC id outside u32.
        """
        service = estimate_service(wec, filter)
        hint = (
            f"is a wec-estimator running with --prefix {self.prefix} serving WEC {wec} (--wecs) "
            f"with the {filter} filter (--filter {filter} or both), and is a plant publishing "
            f"on {sensors_service(wec)}?"
        )
        return Stream(self, Estimate, service, STREAM_QOS, timeout, "estimate", hint)

    def forecasts(
        self, wec: int = 0, filter: str = "ekf", timeout: Optional[float] = None
    ) -> "Stream[ExcitationForecast]":
        """Subscribes to ``wec/{wec}/forecast/{filter}``; like :meth:`estimates`, yielding
        :class:`~wec_client.messages.ExcitationForecast` (f_ex at the horizons
        ``j * horizon_step_s`` with their variances; ``forecast.horizons()`` lists them). The
        estimator sends one every ``[forecast] every_samples`` estimates (default 10)."""
        service = forecast_service(wec, filter)
        hint = (
            f"is a wec-estimator running with --prefix {self.prefix} serving WEC {wec} (--wecs) "
            f"with the {filter} filter and [forecast] enabled, and is a plant publishing on "
            f"{sensors_service(wec)}?"
        )
        return Stream(self, ExcitationForecast, service, HEARTBEAT_QOS, timeout, "forecast", hint)

    def status(
        self, wec: int = 0, filter: str = "ekf", timeout: Optional[float] = None
    ) -> "Stream[EstimatorStatus]":
        """Subscribes to the estimator's 1 Hz heartbeat ``wec/{wec}/status/{filter}``; like
        :meth:`estimates`, yielding :class:`~wec_client.messages.EstimatorStatus`. The estimator
        sends it every ``status_period_s`` (1 s) whether or not sensor samples arrive."""
        service = status_service(wec, filter)
        hint = (
            f"is a wec-estimator running with --prefix {self.prefix} serving WEC {wec} (--wecs) "
            f"with the {filter} filter? It sends a heartbeat every second"
        )
        return Stream(self, EstimatorStatus, service, HEARTBEAT_QOS, timeout, "status", hint)

    def sensors(self, wec: int = 0, timeout: Optional[float] = None) -> "Stream[SensorSample]":
        """Subscribes to ``wec/{wec}/sensors`` (what the plant publishes); see :meth:`estimates`."""
        service = sensors_service(wec)
        hint = f"is a plant (wec-sim run --prefix {self.prefix}, or a bridge) publishing WEC {wec}?"
        return Stream(self, SensorSample, service, STREAM_QOS, timeout, "sensor sample", hint)

    def truth(self, wec: int = 0, timeout: Optional[float] = None) -> "Stream[PlantTruth]":
        """Subscribes to ``wec/{wec}/truth`` (the simulated plant's ground truth); see
        :meth:`estimates`."""
        service = truth_service(wec)
        hint = f"is wec-sim run --prefix {self.prefix} (without --no-truth) simulating WEC {wec}?"
        return Stream(self, PlantTruth, service, STREAM_QOS, timeout, "truth sample", hint)

    def sensor_publisher(self, wec: int = 0) -> "SensorPublisher":
        """A publisher of WEC ``wec``'s sensor samples on ``wec/{wec}/sensors``: what the plant
        or a bridge does, from Python. See :class:`SensorPublisher`."""
        return SensorPublisher(self, wec)

    def farm_estimates(self, filter: str = "ekf", timeout: Optional[float] = None) -> "FarmStream":
        """Subscribes to the estimate batches of a farm daemon (``wec-estimator --wake farm``),
        ``wec/farm/estimate/{filter}``, and returns the stream: iterate it for one numpy array of
        ``ESTIMATE_DTYPE`` per batch (one row per WEC of the sensor batch it answers, in that
        batch's order; copied out of shared memory, the sample released at once). It sleeps on
        the estimates tick ``wec/tick/estimates`` and drains every queued batch after each
        wake-up. ``timeout`` (seconds, ``None``: forever) is the longest wait for the next
        batch; then :class:`WecTimeoutError`. See :class:`FarmStream`.

        ``filter`` is ``"ekf"`` or ``"kf"``; anything else raises ``ValueError``."""
        service = farm_estimate_service(filter)
        hint = (
            f"is a wec-estimator running with --prefix {self.prefix} --wake farm and the {filter} "
            f"filter (--filter {filter} or both), and is a farm publisher (wec-sim run --farm, "
            f"wec-soak publish --farm, a FarmSensorPublisher) sending on {FARM_SENSORS_SERVICE}?"
        )
        return FarmStream(self, Estimate, service, ESTIMATES_TICK_SERVICE, timeout, "estimate batch", hint)

    def farm_sensors(self, timeout: Optional[float] = None) -> "FarmStream":
        """Subscribes to the farm's sensor batches ``wec/farm/sensors`` (what ``wec-sim run
        --farm``, ``wec-soak publish --farm`` or a :class:`FarmSensorPublisher` send; the daemon
        with ``--wake farm`` reads them); like :meth:`farm_estimates`, one array of
        ``SENSOR_SAMPLE_DTYPE`` per batch, following the sensors tick ``wec/tick/sensors``."""
        hint = (
            f"is a farm publisher (wec-sim run --farm, wec-soak publish --farm, a "
            f"FarmSensorPublisher) running with --prefix {self.prefix}?"
        )
        return FarmStream(
            self, SensorSample, FARM_SENSORS_SERVICE, SENSORS_TICK_SERVICE, timeout, "sensor batch", hint
        )

    def farm_sensor_publisher(self, wecs: Sequence[int]) -> "FarmSensorPublisher":
        """A publisher of sensor batches on ``wec/farm/sensors`` for the WECs ``wecs`` (one
        element per WEC and period, in this order), notifying ``wec/tick/sensors`` after each:
        what a bridge of a farm does, for a daemon with ``--wake farm``. See
        :class:`FarmSensorPublisher`. Raises ``ValueError`` for an empty list, a duplicate or
        an id outside u32."""
        return FarmSensorPublisher(self, wecs)

    def collect_estimates(
        self, n: int, wec: int = 0, filter: str = "ekf", timeout: Optional[float] = 10.0
    ) -> np.ndarray:
        """Subscribes to the estimates and returns the next ``n`` of them as a numpy array of
        ``ESTIMATE_DTYPE`` (see :meth:`Stream.collect`; ``timeout`` is the longest wait for
        each next estimate)."""
        with self.estimates(wec, filter, timeout) as stream:
            return stream.collect(n)

    # -- internals -------------------------------------------------------------------------

    def _require_open(self) -> Any:
        if self._node is None:
            raise ValueError(f"{self!r} is closed")
        return self._node

    def _open_topic(self, payload: Type[ctypes.Structure], service: str, qos: Dict[str, Any]) -> Any:
        """Both services of topic ``service`` (publish-subscribe, event), open_or_create with
        ``qos``, as wec-transport's ``open_services`` does."""
        node = self._require_open()
        name = iox2.ServiceName.new(service)
        step = "publish-subscribe service"
        try:
            pubsub = (
                node.service_builder(name)
                .publish_subscribe(payload)
                .max_publishers(qos["max_publishers"])
                .max_subscribers(qos["max_subscribers"])
                .max_nodes(qos["max_nodes"])
                .subscriber_max_buffer_size(qos["subscriber_max_buffer_size"])
                .subscriber_max_borrowed_samples(qos["subscriber_max_borrowed_samples"])
                .history_size(qos["history_size"])
                .enable_safe_overflow(qos["enable_safe_overflow"])
                .open_or_create()
            )
            step = "event service"
            event = (
                node.service_builder(name)
                .event()
                .max_notifiers(qos["max_publishers"])
                .max_listeners(qos["max_subscribers"])
                .max_nodes(qos["max_nodes"])
                .open_or_create()
            )
        except Exception as e:
            raise self._open_error(service, step, payload, e) from e
        return pubsub, event

    def _open_batch(self, payload: Type[ctypes.Structure], service: str) -> Any:
        """Batch service ``service`` (publish-subscribe of a slice of ``payload``, no event
        service), open_or_create with ``BATCH_QOS``, as wec-transport's ``open_batch_service``."""
        node = self._require_open()
        qos = BATCH_QOS
        try:
            return (
                node.service_builder(iox2.ServiceName.new(service))
                .publish_subscribe(iox2.Slice[payload])
                .max_publishers(qos["max_publishers"])
                .max_subscribers(qos["max_subscribers"])
                .max_nodes(qos["max_nodes"])
                .subscriber_max_buffer_size(qos["subscriber_max_buffer_size"])
                .subscriber_max_borrowed_samples(qos["subscriber_max_borrowed_samples"])
                .history_size(qos["history_size"])
                .enable_safe_overflow(qos["enable_safe_overflow"])
                .open_or_create()
            )
        except Exception as e:
            raise self._open_error(service, "batch service", payload, e) from e

    def _open_tick(self, service: str) -> Any:
        """Tick event service ``service``, open_or_create with ``TICK_QOS`` (wec-transport's
        ``open_tick``)."""
        node = self._require_open()
        try:
            return (
                node.service_builder(iox2.ServiceName.new(service))
                .event()
                .max_notifiers(TICK_QOS["max_notifiers"])
                .max_listeners(TICK_QOS["max_listeners"])
                .max_nodes(TICK_QOS["max_nodes"])
                .open_or_create()
            )
        except Exception as e:
            text = f"{type(e).__name__}: {e}"
            raise ServiceOpenError(
                f"cannot open the tick event service {service!r} in deployment {self.prefix!r}: "
                f"{text} ({_open_hint(text)})"
            ) from e

    def _open_error(
        self, service: str, step: str, payload: Type[ctypes.Structure], e: Exception
    ) -> ServiceOpenError:
        text = f"{type(e).__name__}: {e}"
        return ServiceOpenError(
            f"cannot open the {step} {service!r} (payload {type_name_of(payload)}, "
            f"{ctypes.sizeof(payload)} bytes) in deployment {self.prefix!r}: {text} ({_open_hint(text)})"
        )


class Stream(Generic[T]):
    """A subscription to one topic: an iterator over its samples (copies), and a context
    manager that unsubscribes at exit. Made by :meth:`Deployment.estimates`,
    :meth:`Deployment.status`, :meth:`Deployment.sensors`, :meth:`Deployment.truth`.

    ``for item in stream`` waits for each next item for at most ``stream.timeout`` seconds
    (``None``: forever), then raises :class:`WecTimeoutError`; it ends (``StopIteration``) only
    after :meth:`close`. The wait sleeps on the topic's event service (the publisher notifies
    after every sample) in slices of at most :data:`WAIT_SLICE_S`, so Ctrl-C, signal handlers
    and timeouts take effect within 0.1 s.

    For a loop of one's own (periodic work while waiting): :meth:`receive` (non-blocking),
    :meth:`poll` (wait up to a timeout, then take all that is queued), :meth:`wait`.
    """

    def __init__(
        self,
        deployment: Deployment,
        payload: Type[T],
        service: str,
        qos: Dict[str, Any],
        timeout: Optional[float],
        what: str,
        hint: str,
    ) -> None:
        #: The payload structure (``Estimate``, ...).
        self.payload: Type[T] = payload
        #: The service name (``wec/0/estimate/ekf``, ...).
        self.service: str = service
        #: The deployment prefix.
        self.prefix: str = deployment.prefix
        #: The longest wait for the next item when iterating (seconds; ``None``: forever).
        self.timeout: Optional[float] = _check_timeout(timeout)
        #: Items received so far.
        self.received: int = 0
        #: ``monotonic_ns()`` right after the last item was taken from the queue (0: none yet).
        self.last_receive_ns: int = 0
        self._what = what
        self._hint = hint
        self._size = ctypes.sizeof(payload)
        self._pubsub, self._event = deployment._open_topic(payload, service, qos)
        try:
            self._subscriber: Any = (
                self._pubsub.subscriber_builder().buffer_size(qos["subscriber_max_buffer_size"]).create()
            )
            self._listener: Any = self._event.listener_builder().create()
        except Exception as e:
            raise deployment._open_error(service, "subscriber", payload, e) from e
        deployment._ports.add(self)

    # -- receiving ---------------------------------------------------------------------------

    def receive(self) -> Optional[T]:
        """The oldest queued item, copied out of shared memory (the slot is released at once),
        or ``None`` if none is queued. Never blocks."""
        item = self.payload()
        return item if self._receive_into(ctypes.addressof(item)) else None

    def _receive_into(self, address: int) -> bool:
        """Copies the oldest queued item to ``address``; False if none is queued."""
        if self._subscriber is None:
            raise ValueError(f"the stream of {self.service} is closed")
        sample = self._subscriber.receive()
        if sample is None:
            return False
        try:
            ctypes.memmove(address, sample.payload_ptr, self._size)
        finally:
            # A subscriber may hold only subscriber_max_borrowed_samples (2) samples.
            sample.delete()
        self.received += 1
        self.last_receive_ns = monotonic_ns()
        return True

    def has_samples(self) -> bool:
        """Whether an item is queued (:meth:`receive` would return one)."""
        if self._subscriber is None:
            return False
        return bool(self._subscriber.has_samples())

    def wait(self, timeout: Optional[float]) -> bool:
        """Sleeps until an item is queued or ``timeout`` seconds pass (``None``: forever);
        returns whether an item is queued. Consumes the topic's pending notifications."""
        return _sliced_wait(
            self.has_samples,
            lambda: self._subscriber is not None,
            self._sleep,
            _check_timeout(timeout),
        )

    def poll(self, timeout: Optional[float] = WAIT_SLICE_S) -> List[T]:
        """Every queued item (copies, oldest first); if none is queued, waits up to ``timeout``
        seconds for one first. An empty list if nothing arrived."""
        if not self.has_samples():
            self.wait(timeout)
        items: List[T] = []
        while True:
            item = self.receive()
            if item is None:
                return items
            items.append(item)

    def get(self, timeout: Optional[float] = None) -> T:
        """The next item, waiting at most ``timeout`` seconds (``None``: forever) for it; raises
        :class:`WecTimeoutError` when the timeout passes."""
        timeout = _check_timeout(timeout)
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            item = self.receive()
            if item is not None:
                return item
            slice_s = WAIT_SLICE_S
            if deadline is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise self._timeout_error(timeout, 0)  # type: ignore[arg-type]
                slice_s = min(slice_s, remaining)
            self._sleep(slice_s)

    def take(self, n: int, timeout: Optional[float] = None) -> List[T]:
        """The next ``n`` items (``timeout``: the longest wait for each)."""
        return [self.get(timeout if timeout is not None else self.timeout) for _ in range(n)]

    def collect(self, n: int, timeout: Optional[float] = None) -> np.ndarray:
        """The next ``n`` items as a numpy array of the payload's dtype (``ESTIMATE_DTYPE`` for
        estimates), copied from shared memory straight into the array. ``timeout`` (default:
        the stream's) is the longest wait for each next item: when it passes, raises
        :class:`WecTimeoutError` whose ``received`` says how many had arrived."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"invalid count {n!r}: must be an integer >= 0")
        timeout = _check_timeout(timeout if timeout is not None else self.timeout)
        out = np.zeros(n, dtype=DTYPES[self.payload])
        base = out.ctypes.data
        i = 0
        deadline = None if timeout is None else time.monotonic() + timeout
        while i < n:
            if self._receive_into(base + i * self._size):
                i += 1
                if timeout is not None:
                    deadline = time.monotonic() + timeout
                continue
            slice_s = WAIT_SLICE_S
            if deadline is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise self._timeout_error(timeout, i, n)  # type: ignore[arg-type]
                slice_s = min(slice_s, remaining)
            self._sleep(slice_s)
        return out

    def __iter__(self) -> Iterator[T]:
        return self

    def __next__(self) -> T:
        if self._subscriber is None:
            raise StopIteration
        return self.get(self.timeout)

    @property
    def publisher_count(self) -> int:
        """Publishers connected to the topic now, in every process of the deployment."""
        if self._pubsub is None:
            return 0
        return int(self._pubsub.dynamic_config.number_of_publishers)

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._subscriber is None

    def close(self) -> None:
        """Unsubscribes (idempotent); iteration then stops."""
        for port in (self._subscriber, self._listener):
            if port is not None:
                port.delete()
        self._subscriber = self._listener = None
        self._pubsub = self._event = None

    def __enter__(self) -> "Stream[T]":
        return self

    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Stream({self.service!r}, prefix={self.prefix!r}, received={self.received})"

    # -- internals -------------------------------------------------------------------------

    def _sleep(self, seconds: float) -> None:
        """One bounded sleep on the event service (returns early when notified)."""
        if self._listener is None:
            time.sleep(seconds)
            return
        try:
            # Consumes the pending notifications; samples are taken by receive().
            self._listener.timed_wait(iox2.Duration.from_nanos(max(1, int(seconds * 1e9))))
        except iox2.ListenerWaitError as e:
            # A signal interrupted the wait: return, so Python runs its handler (Ctrl-C raises
            # KeyboardInterrupt at the next bytecode) and the caller checks its stop condition.
            if "Interrupt" not in str(e):
                raise

    def _timeout_error(self, timeout: float, received: int, wanted: Optional[int] = None) -> WecTimeoutError:
        got = "" if wanted is None else f" ({received} of {wanted} received)"
        publishers = self.publisher_count
        who = "no process publishes it" if publishers == 0 else f"{publishers} publisher(s) connected"
        return WecTimeoutError(
            f"no {self._what} on {self.service} in deployment {self.prefix!r} within {timeout:g} s"
            f"{got}; {who}: {self._hint}",
            service=self.service,
            prefix=self.prefix,
            timeout_s=timeout,
            received=received,
        )


class _PublisherPorts:
    """What both publishers share: their publisher and notifier ports, the subscriber count,
    the wait for subscribers and closing. A subclass sets ``service``, ``prefix``,
    ``_publisher``, ``_notifier`` and ``_pubsub`` and names what to check in
    :meth:`_no_subscriber_hint`."""

    service: str
    prefix: str
    _publisher: Any
    _notifier: Any
    _pubsub: Any

    def _no_subscriber_hint(self) -> str:
        raise NotImplementedError

    @property
    def subscriber_count(self) -> int:
        """Subscribers connected to the service now (the estimator has one per WEC it serves,
        a farm daemon one per thread)."""
        if self._pubsub is None:
            return 0
        return int(self._pubsub.dynamic_config.number_of_subscribers)

    def wait_for_subscribers(self, n: int = 1, timeout: float = 10.0) -> None:
        """Waits until at least ``n`` subscribers are connected (samples sent before a
        subscriber connects are not replayed to it); raises :class:`WecTimeoutError` after
        ``timeout`` seconds."""
        timeout_s = _check_timeout(timeout)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while self.subscriber_count < n:
            if deadline is not None and time.monotonic() >= deadline:
                raise WecTimeoutError(
                    f"{self.subscriber_count} of {n} subscriber(s) on {self.service} in deployment "
                    f"{self.prefix!r} after {timeout_s:g} s: is a wec-estimator running with "
                    f"--prefix {self.prefix} {self._no_subscriber_hint()}?",
                    service=self.service,
                    prefix=self.prefix,
                    timeout_s=timeout_s or 0.0,
                )
            time.sleep(0.01)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._publisher is None

    def close(self) -> None:
        """Closes the publisher and notifier (idempotent)."""
        for port in (self._publisher, self._notifier):
            if port is not None:
                port.delete()
        self._publisher = self._notifier = None
        self._pubsub = None

    def __enter__(self: "_P") -> "_P":
        return self

    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()


_P = TypeVar("_P", bound=_PublisherPorts)


class SensorPublisher(_PublisherPorts):
    """Publishes one WEC's sensor samples on ``wec/{id}/sensors``, as the Rust plant publisher
    (``TopicPublisher::<SensorSample>::send_with``) does: loan a sample, fill it, stamp
    ``send_time_ns`` with ``CLOCK_MONOTONIC``, send, then notify the event service (event id 0)
    so the estimator wakes. Made by :meth:`Deployment.sensor_publisher`; a context manager.
    """

    def __init__(self, deployment: Deployment, wec: int) -> None:
        #: The WEC id written into every sample.
        self.wec_id: int = check_wec_id(wec)
        #: The service name.
        self.service: str = sensors_service(wec)
        #: The deployment prefix.
        self.prefix: str = deployment.prefix
        #: Samples published so far.
        self.published: int = 0
        self._pubsub, self._event = deployment._open_topic(SensorSample, self.service, STREAM_QOS)
        try:
            self._publisher: Any = self._pubsub.publisher_builder().create()
            self._notifier: Any = self._event.notifier_builder().create()
        except Exception as e:
            raise deployment._open_error(self.service, "publisher", SensorSample, e) from e
        deployment._ports.add(self)

    def publish(self, seq: int, sample_time_ns: int, z_m: float, f_em_n: float) -> SensorSample:
        """Sends one sample and notifies; returns a copy of what was sent.

        ``seq``: +1 per sample from 0 (the estimator bridges gaps and drops duplicates);
        ``sample_time_ns``: the sample instant in the publisher's time base (ns since its start,
        non-decreasing); ``z_m``: measured heave position (m); ``f_em_n``: measured PTO force
        (N). ``flags`` get ``SENSOR_Z_VALID`` / ``SENSOR_F_EM_VALID`` iff the value is finite (a
        NaN marks a missing measurement; the estimator then predicts only). ``send_time_ns`` is
        ``CLOCK_MONOTONIC`` right before the send. Raises ``ValueError`` for a ``seq`` or
        ``sample_time_ns`` outside u64.
        """
        if self._publisher is None:
            raise ValueError(f"the publisher of {self.service} is closed")
        _check_u64(seq, "seq")
        _check_u64(sample_time_ns, "sample_time_ns")
        z = float(z_m)
        f = float(f_em_n)
        sample = SensorSample(
            seq=seq,
            sample_time_ns=sample_time_ns,
            send_time_ns=0,
            z_m=z,
            f_em_n=f,
            wec_id=self.wec_id,
            flags=sensor_flags(z, f),
        )
        loan = self._publisher.loan_uninit()
        sample.send_time_ns = monotonic_ns()
        loan.write_payload(sample).send()
        self._notifier.notify()
        self.published += 1
        return sample

    def _no_subscriber_hint(self) -> str:
        return f"serving WEC {self.wec_id} (--wec-ids)"

    def close(self) -> None:
        """Closes the publisher and notifier (idempotent)."""
        super().close()
        self._event = None

    def __repr__(self) -> str:
        return f"SensorPublisher({self.service!r}, prefix={self.prefix!r}, published={self.published})"



def _listener_sleep(listener: Any, seconds: float) -> None:
    """One bounded sleep on ``listener`` (returns early when notified; consumes the pending
    notifications). A signal's interruption returns, so Python runs its handler."""
    try:
        listener.timed_wait(iox2.Duration.from_nanos(max(1, int(seconds * 1e9))))
    except iox2.ListenerWaitError as e:
        if "Interrupt" not in str(e):
            raise


class FarmStream:
    """A subscription to a farm batch service (``wec/farm/estimate/{filter}`` or
    ``wec/farm/sensors``): an iterator over its batches, each a numpy structured array (one row
    per element of the slice; ``ESTIMATE_DTYPE`` or ``SENSOR_SAMPLE_DTYPE``) copied out of
    shared memory before the sample is released; a context manager that unsubscribes at exit.
    Made by :meth:`Deployment.farm_estimates` and :meth:`Deployment.farm_sensors`.

    A batch service has no event service of its own: the stream listens on the tick its
    publishers notify (``wec/tick/estimates``, ``wec/tick/sensors``), and on each wake-up first
    consumes the tick's notifications, then takes every queued batch (``messages/README.md``,
    "Farm batches"), so a batch sent meanwhile notifies anew and no wake-up is lost. The wait
    sleeps in iceoryx2's timed wait in slices of at most :data:`WAIT_SLICE_S`, so Ctrl-C, signal
    handlers and timeouts take effect within 0.1 s. The tick is also notified for passes that
    send no batch of this service; such wake-ups yield nothing.

    ``for batch in stream`` waits for each next batch for at most ``stream.timeout`` seconds
    (``None``: forever), then raises :class:`WecTimeoutError`; it ends (``StopIteration``) only
    after :meth:`close`. For a loop of one's own: :meth:`receive` (non-blocking), :meth:`wait`,
    :meth:`poll` (everything queued), :meth:`get`.
    """

    def __init__(
        self,
        deployment: Deployment,
        payload: Type[ctypes.Structure],
        service: str,
        tick: str,
        timeout: Optional[float],
        what: str,
        hint: str,
    ) -> None:
        #: The element structure (``Estimate`` or ``SensorSample``).
        self.payload: Type[ctypes.Structure] = payload
        #: The element dtype of every batch array.
        self.dtype: np.dtype = DTYPES[payload]
        #: The batch service's name (``wec/farm/estimate/ekf``, ...).
        self.service: str = service
        #: The tick it follows (``wec/tick/estimates``, ...).
        self.tick: str = tick
        #: The deployment prefix.
        self.prefix: str = deployment.prefix
        #: The longest wait for the next batch when iterating (seconds; ``None``: forever).
        self.timeout: Optional[float] = _check_timeout(timeout)
        #: Batches taken from the queue so far, and their rows.
        self.received: int = 0
        self.received_rows: int = 0
        #: ``monotonic_ns()`` right after the batch last returned was taken from iceoryx2's
        #: queue (0: none yet): its receipt time, for a latency ``last_receive_ns -
        #: batch["sensor_send_time_ns"]`` (after :meth:`poll`: the last batch's).
        self.last_receive_ns: int = 0
        self._what = what
        self._hint = hint
        self._size = ctypes.sizeof(payload)
        # Batches taken from iceoryx2 but not yet returned, with their receipt times.
        self._queue: Deque[Tuple[np.ndarray, int]] = collections.deque()
        self._pubsub: Any = deployment._open_batch(payload, service)
        event = deployment._open_tick(tick)
        try:
            self._subscriber: Any = (
                self._pubsub.subscriber_builder().buffer_size(BATCH_QOS["subscriber_max_buffer_size"]).create()
            )
            self._listener: Any = event.listener_builder().create()
        except Exception as e:
            raise deployment._open_error(service, "subscriber", payload, e) from e
        deployment._ports.add(self)

    # -- receiving ---------------------------------------------------------------------------

    def _take(self) -> Optional[Tuple[np.ndarray, int]]:
        """The oldest batch queued in iceoryx2, copied out (the sample released), and its
        receipt time; None if none is queued."""
        if self._subscriber is None:
            raise ValueError(f"the stream of {self.service} is closed")
        sample = self._subscriber.receive()
        if sample is None:
            return None
        try:
            # The element count from the header: iceoryx2 0.10's Python ``sample.payload()``
            # gives a Slice whose len() is the payload's size in bytes, not in elements
            # (eclipse-iceoryx/iceoryx2#1533).
            n = int(sample.header.number_of_elements)
            out = np.empty(n, dtype=self.dtype)
            if n:
                ctypes.memmove(out.ctypes.data, sample.payload_ptr, n * self._size)
        finally:
            # A subscriber may hold only subscriber_max_borrowed_samples (2) samples.
            sample.delete()
        self.received += 1
        self.received_rows += n
        return out, monotonic_ns()

    def _drain(self) -> int:
        """Consumes the tick's pending notifications, then moves every queued batch into this
        stream's own queue; returns how many were taken."""
        if self._listener is not None:
            try:
                self._listener.try_wait()
            except iox2.ListenerWaitError as e:
                if "Interrupt" not in str(e):
                    raise
        taken = 0
        while True:
            item = self._take()
            if item is None:
                return taken
            self._queue.append(item)
            taken += 1

    def receive(self) -> Optional[np.ndarray]:
        """The oldest batch (taking every queued one into this stream's queue first if it is
        empty), or ``None`` if none is queued. Never blocks."""
        if not self._queue:
            self._drain()
        return self._pop() if self._queue else None

    def _pop(self) -> np.ndarray:
        batch, self.last_receive_ns = self._queue.popleft()
        return batch

    def wait(self, timeout: Optional[float]) -> bool:
        """Sleeps until a batch is queued or ``timeout`` seconds pass (``None``: forever);
        returns whether one is (:meth:`receive` then returns it)."""
        timeout = _check_timeout(timeout)
        return bool(self._queue) or self._wait_and_drain(timeout)

    def poll(self, timeout: Optional[float] = WAIT_SLICE_S) -> List[np.ndarray]:
        """Every queued batch (oldest first); if none is queued, waits up to ``timeout`` seconds
        (``None``: forever) for one first. An empty list if nothing arrived."""
        timeout = _check_timeout(timeout)
        if not self._queue:
            self._wait_and_drain(timeout)
        items = [batch for batch, _ in self._queue]
        if self._queue:
            self.last_receive_ns = self._queue[-1][1]
        self._queue.clear()
        return items

    def get(self, timeout: Optional[float] = None) -> np.ndarray:
        """The next batch, waiting at most ``timeout`` seconds (``None``: forever) for it; raises
        :class:`WecTimeoutError` when the timeout passes."""
        timeout = _check_timeout(timeout)
        if not self._queue and not self._wait_and_drain(timeout):
            raise self._timeout_error(timeout)  # type: ignore[arg-type]
        return self._pop()

    def _wait_and_drain(self, timeout: Optional[float]) -> bool:
        """Drains; while nothing came, sleeps on the tick (slices of WAIT_SLICE_S) until
        ``timeout`` passes. Whether a batch is in this stream's queue."""
        return _sliced_wait(
            lambda: self._drain() > 0,
            lambda: self._subscriber is not None,
            lambda slice_s: _listener_sleep(self._listener, slice_s),
            timeout,
        )

    def __iter__(self) -> Iterator[np.ndarray]:
        return self

    def __next__(self) -> np.ndarray:
        if self._subscriber is None:
            raise StopIteration
        return self.get(self.timeout)

    @property
    def publisher_count(self) -> int:
        """Publishers connected to the batch service now (a farm daemon: one per thread)."""
        if self._pubsub is None:
            return 0
        return int(self._pubsub.dynamic_config.number_of_publishers)

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._subscriber is None

    def close(self) -> None:
        """Unsubscribes (idempotent); iteration then stops. Batches already taken into this
        stream's queue are dropped."""
        for port in (self._subscriber, self._listener):
            if port is not None:
                port.delete()
        self._subscriber = self._listener = None
        self._pubsub = None
        self._queue.clear()

    def __enter__(self) -> "FarmStream":
        return self

    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"FarmStream({self.service!r}, tick={self.tick!r}, prefix={self.prefix!r}, "
            f"received={self.received})"
        )

    def _timeout_error(self, timeout: float) -> WecTimeoutError:
        publishers = self.publisher_count
        who = "no process publishes it" if publishers == 0 else f"{publishers} publisher(s) connected"
        return WecTimeoutError(
            f"no {self._what} on {self.service} in deployment {self.prefix!r} within {timeout:g} s; "
            f"{who}: {self._hint}",
            service=self.service,
            prefix=self.prefix,
            timeout_s=timeout,
            received=self.received,
        )


def _u64_per_wec(value: Any, n: int, name: str) -> np.ndarray:
    """``value`` (one integer for every WEC, or a 1-d sequence of ``n``) as ``n`` u64s;
    ``ValueError`` for another length or shape, a non-integer or a value outside u64."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        return np.full(n, _check_u64(int(value), name), dtype=np.uint64)
    rule = f"must be one integer in 0..=2**64-1 (u64) for all WECs, or one per WEC ({n})"
    arr = np.asarray(value)
    if arr.ndim != 1 or arr.shape[0] != n:
        what = f"{arr.shape[0]} values" if arr.ndim == 1 else f"shape {arr.shape}"
        raise ValueError(f"invalid {name}: {what} for {n} WEC(s): {rule}")
    if arr.dtype.kind in "iu":
        if arr.dtype.kind == "i" and n and int(arr.min()) < 0:
            raise ValueError(f"invalid {name}: {int(arr.min())} is negative: {rule}")
        return arr.astype(np.uint64)
    if arr.dtype == object and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= int(v) <= _U64_MAX
        for v in arr
    ):
        return np.array([int(v) for v in arr], dtype=np.uint64)
    raise ValueError(f"invalid {name} (dtype {arr.dtype}): {rule}")


def _f64_per_wec(value: Any, n: int, name: str) -> np.ndarray:
    """``value`` (a 1-d sequence of ``n`` numbers) as ``n`` f64s; ``ValueError`` otherwise."""
    rule = f"must be a 1-d array of one number per WEC ({n}; NaN marks a missing measurement)"
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"invalid {name}: {e}: {rule}") from None
    if arr.ndim != 1 or arr.shape[0] != n:
        what = f"{arr.shape[0]} values" if arr.ndim == 1 else f"shape {arr.shape}"
        raise ValueError(f"invalid {name}: {what} for {n} WEC(s): {rule}")
    return arr


class FarmSensorPublisher(_PublisherPorts):
    """Publishes the sensor samples of many WECs as one batch per period on ``wec/farm/sensors``
    (a slice of ``SensorSample``, one element per WEC of ``wecs``, in that order), then notifies
    the sensors tick ``wec/tick/sensors``, as the Rust farm publishers (``BatchPublisher`` in
    ``wec-sim run --farm`` / ``wec-soak publish --farm``) do; read by ``wec-estimator --wake
    farm``. Made by :meth:`Deployment.farm_sensor_publisher`; a context manager.

    The publisher's shared memory is sized once, for ``len(wecs)`` elements. Several publishers
    may feed one daemon, each with its own WECs.
    """

    def __init__(self, deployment: Deployment, wecs: Sequence[int]) -> None:
        try:
            if isinstance(wecs, (str, bytes)):
                raise TypeError
            items = list(wecs)
        except TypeError:
            raise ValueError(f"invalid WEC list {wecs!r}: must be a sequence of WEC ids") from None
        ids = [check_wec_id(int(w)) if isinstance(w, np.integer) else check_wec_id(w) for w in items]
        if not ids:
            raise ValueError("empty WEC list: a farm sensor publisher needs at least one WEC id")
        dups = sorted(w for w, k in collections.Counter(ids).items() if k > 1)
        if dups:
            raise ValueError(f"duplicate WEC id(s) {dups} in the WEC list: each WEC once per batch")
        #: The WEC ids, in batch order.
        self.wec_ids: np.ndarray = np.array(ids, dtype=np.uint32)
        #: The service name (``wec/farm/sensors``) and the tick notified after each batch.
        self.service: str = FARM_SENSORS_SERVICE
        self.tick: str = SENSORS_TICK_SERVICE
        #: The deployment prefix.
        self.prefix: str = deployment.prefix
        #: Batches published so far.
        self.published: int = 0
        self._n = len(ids)
        self._pubsub: Any = deployment._open_batch(SensorSample, self.service)
        event = deployment._open_tick(self.tick)
        try:
            self._publisher: Any = (
                self._pubsub.publisher_builder()
                .initial_max_slice_len(self._n)
                .allocation_strategy(iox2.AllocationStrategy.Static)
                .create()
            )
            self._notifier: Any = event.notifier_builder().create()
        except Exception as e:
            raise deployment._open_error(self.service, "publisher", SensorSample, e) from e
        deployment._ports.add(self)

    def __len__(self) -> int:
        return self._n

    def publish(self, seq: Any, sample_time_ns: Any, z_m: Any, f_em_n: Any) -> np.ndarray:
        """Sends one batch (one ``SensorSample`` per WEC) and notifies the tick; returns a copy
        of what was sent (an array of ``SENSOR_SAMPLE_DTYPE``).

        ``seq`` and ``sample_time_ns``: one integer for all WECs, or one per WEC (u64);
        ``z_m`` and ``f_em_n``: one value per WEC (arrays of ``len(wecs)``), in the order of
        ``wecs``. ``flags`` get ``SENSOR_Z_VALID`` / ``SENSOR_F_EM_VALID`` iff the value is
        finite (NaN marks a missing measurement). ``send_time_ns`` (every element) is
        ``CLOCK_MONOTONIC`` right before the send. Raises ``ValueError`` for an array of another
        length or shape, a non-numeric value, or an integer outside u64; nothing is sent then.
        """
        if self._publisher is None:
            raise ValueError(f"the farm publisher of {self.service} is closed")
        n = self._n
        seqs = _u64_per_wec(seq, n, "seq")
        times = _u64_per_wec(sample_time_ns, n, "sample_time_ns")
        z = _f64_per_wec(z_m, n, "z_m")
        f = _f64_per_wec(f_em_n, n, "f_em_n")
        batch = np.zeros(n, dtype=SENSOR_SAMPLE_DTYPE)
        batch["seq"] = seqs
        batch["sample_time_ns"] = times
        batch["z_m"] = z
        batch["f_em_n"] = f
        batch["wec_id"] = self.wec_ids
        batch["flags"] = np.where(np.isfinite(z), SENSOR_Z_VALID, 0) | np.where(
            np.isfinite(f), SENSOR_F_EM_VALID, 0
        )
        loan = self._publisher.loan_slice_uninit(n)
        batch["send_time_ns"] = monotonic_ns()
        ctypes.memmove(loan.payload_ptr, batch.ctypes.data, batch.nbytes)
        loan.assume_init().send()
        self._notifier.notify()
        self.published += 1
        return batch

    def _no_subscriber_hint(self) -> str:
        return "--wake farm"

    def __repr__(self) -> str:
        return (
            f"FarmSensorPublisher({self.service!r}, wecs={len(self)}, prefix={self.prefix!r}, "
            f"published={self.published})"
        )
