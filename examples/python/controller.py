#!/usr/bin/env python3
"""A controller's subscription to one WEC's estimates, in Python over iceoryx2 0.10.0.

Subscribes to ``wec/{id}/estimate/{ekf|kf}`` of the deployment with iceoryx2 prefix ``--prefix``,
sleeps on the event service of the same name (the estimator notifies after every estimate),
prints f_ex, v and the end-to-end latency (this process's CLOCK_MONOTONIC at receipt minus the
sensor sample's send time) once per second, and with ``--record FILE`` writes every estimate it
received to CSV with the columns of ``wec-record --topic estimate``:

    t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq

(``t_s`` = the sample time in exact decimal seconds; floats in Rust's ``{}`` format, so the files are textually
identical to the Rust recorder's and parse back to the same bits).

    pip install iceoryx2==0.10.0       # see README.md
    python controller.py --prefix wec_ --wec 0 --filter ekf --duration 10 --record est.csv

Prints ``ready: ...`` on stderr once subscribed; exits 0 after ``--duration`` seconds or on
SIGINT / SIGTERM, with a summary (samples, lost, latency percentiles) on stderr.
"""

import argparse
import ctypes
import importlib.metadata
import os
import signal
import sys
import time
from array import array

import iceoryx2 as iox2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from wec_messages import (  # noqa: E402
    DEFAULT_PREFIX,
    ESTIMATE_CONVERGING,
    STREAM_QOS,
    Estimate,
    estimate_service,
    rust_f64,
    t_s_text,
)

CSV_HEADER = "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq"
ICEORYX2_VERSION = "0.10.0"  # must equal the Rust side's (workspace Cargo.toml: iceoryx2 = "=0.10.0")
WAIT_SLICE_S = 0.1  # longest single sleep: bounds the reaction to a stop signal and deadline


def monotonic_ns() -> int:
    """CLOCK_MONOTONIC in ns: the clock of every *_send_time_ns / receive_time_ns field."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--prefix",
        default=DEFAULT_PREFIX,
        help="iceoryx2 prefix of the deployment (the --prefix of the wec-* binaries; "
        f"default {DEFAULT_PREFIX!r})",
    )
    p.add_argument("--wec", type=int, default=0, help="WEC id (default 0)")
    p.add_argument("--filter", choices=["ekf", "kf"], default="ekf", help="estimator (default ekf)")
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="stop after S seconds (default 0: until SIGINT/SIGTERM)",
    )
    p.add_argument("--record", metavar="FILE", help="write every received estimate to this CSV file")
    p.add_argument("--quiet", action="store_true", help="no per-second lines on stdout")
    return p.parse_args(argv)


def open_estimates(prefix: str, service: str):
    """Node, subscriber and listener on ``service`` in deployment ``prefix``."""
    # Start from iceoryx2's built-in defaults, as our Rust processes do (not from an
    # iceoryx2.toml found in the working directory), and set the deployment prefix.
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(prefix)
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("wec_py_controller"))
        .config(config)
        # We handle SIGINT/SIGTERM ourselves (Python's signal module), as the Rust side does.
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    # Remove what crashed processes of this deployment left behind, so services reopen.
    node.try_cleanup_dead_nodes()
    name = iox2.ServiceName.new(service)
    q = STREAM_QOS
    # open_or_create with the QoS of our processes (TopicSpec::STREAM): if this client is the
    # first, the service it creates can be opened by the estimator; if the estimator was first,
    # iceoryx2 checks the existing service offers at least this (safe overflow: equal).
    pubsub = (
        node.service_builder(name)
        .publish_subscribe(Estimate)
        .max_publishers(q["max_publishers"])
        .max_subscribers(q["max_subscribers"])
        .max_nodes(q["max_nodes"])
        .subscriber_max_buffer_size(q["subscriber_max_buffer_size"])
        .subscriber_max_borrowed_samples(q["subscriber_max_borrowed_samples"])
        .history_size(q["history_size"])
        .enable_safe_overflow(q["enable_safe_overflow"])
        .open_or_create()
    )
    subscriber = pubsub.subscriber_builder().buffer_size(q["subscriber_max_buffer_size"]).create()
    event = (
        node.service_builder(name)
        .event()
        .max_notifiers(q["max_publishers"])
        .max_listeners(q["max_subscribers"])
        .max_nodes(q["max_nodes"])
        .open_or_create()
    )
    listener = event.listener_builder().create()
    return node, subscriber, listener


def percentile(sorted_values, p: float) -> int:
    if not sorted_values:
        return 0
    i = min(len(sorted_values) - 1, int(round(p / 100.0 * (len(sorted_values) - 1))))
    return sorted_values[i]


def main(argv=None) -> int:
    args = parse_args(argv)
    service = estimate_service(args.wec, args.filter)

    stop = False

    def request_stop(signum, _frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)

    installed = importlib.metadata.version("iceoryx2")
    if installed != ICEORYX2_VERSION:
        print(
            f"warning: iceoryx2 {installed} installed, the WEC services use {ICEORYX2_VERSION}: "
            "processes of different iceoryx2 versions cannot open each other's services "
            "(pip install -r requirements.txt)",
            file=sys.stderr,
        )

    try:
        node, subscriber, listener = open_estimates(args.prefix, service)
    except Exception as e:  # iceoryx2 raises one exception class per failure kind
        text = f"{type(e).__name__}: {e}"
        if "IncompatibleTypes" in text:
            hint = "the service's payload type (name, size, alignment) differs from Estimate's"
        elif "SemanticString" in text:
            hint = "--prefix must be a valid file name (letters, digits, _ - .)"
        elif "DoesNotSupport" in text or "Incompatible" in text:
            hint = "the existing service was created with a smaller or different QoS"
        else:
            hint = f"is the iceoryx2 package {ICEORYX2_VERSION}, as on the Rust side?"
        print(
            f"error: cannot subscribe to {service} with prefix {args.prefix!r}: {text} ({hint})",
            file=sys.stderr,
        )
        return 1

    record = open(args.record, "w", buffering=1 << 16) if args.record else None
    if record:
        record.write(CSV_HEADER + "\n")

    print(
        f"ready: subscribed to {service} (prefix {args.prefix!r}, iceoryx2 {installed}, "
        f"payload {Estimate.type_name()} {ctypes.sizeof(Estimate)} bytes)",
        file=sys.stderr,
        flush=True,
    )

    start_ns = monotonic_ns()
    deadline_ns = start_ns + int(args.duration * 1e9) if args.duration > 0 else None
    next_report_ns = start_ns + 1_000_000_000
    latencies = array("q")  # ns, every received estimate
    received = 0
    lost = 0
    first_seq = last_seq = None
    last = None
    window_n = 0
    window_lat_sum = 0
    window_lat_max = 0
    wait = iox2.Duration.from_secs_f64(WAIT_SLICE_S)

    try:
        while not stop:
            now = monotonic_ns()
            if deadline_ns is not None and now >= deadline_ns:
                break
            # Sleep until the estimator notifies (it does after every estimate); consumes the
            # pending notifications. Samples are then drained below.
            if deadline_ns is not None and deadline_ns - now < WAIT_SLICE_S * 1e9:
                timeout = iox2.Duration.from_nanos(max(1, deadline_ns - now))
            else:
                timeout = wait
            try:
                listener.timed_wait(timeout)
            except iox2.ListenerWaitError as e:
                # A signal (ours: SIGTERM/SIGINT, or any other) interrupted the wait.
                if "Interrupt" not in str(e):
                    raise
            while True:
                sample = subscriber.receive()
                if sample is None:
                    break
                recv_ns = monotonic_ns()
                # Copy out of shared memory and release the slot at once (a subscriber may
                # hold only subscriber_max_borrowed_samples = 2).
                est = Estimate.from_buffer_copy(sample.payload().contents)
                sample.delete()
                latency = recv_ns - est.sensor_send_time_ns
                latencies.append(latency)
                received += 1
                if last_seq is not None and est.seq > last_seq + 1:
                    lost += est.seq - last_seq - 1
                if first_seq is None:
                    first_seq = est.seq
                last_seq = est.seq
                last = est
                window_n += 1
                window_lat_sum += latency
                window_lat_max = max(window_lat_max, latency)
                if record:
                    record.write(
                        f"{t_s_text(est.sample_time_ns)},{rust_f64(est.f_ex_n)},"
                        f"{rust_f64(est.v_mps)},{rust_f64(est.z_m)},{rust_f64(est.var_f_ex_n2)},"
                        f"{rust_f64(est.var_v_m2ps2)},{rust_f64(est.nis)},{est.flags},{est.seq}\n"
                    )
            now = monotonic_ns()
            if now >= next_report_ns:
                next_report_ns += 1_000_000_000 * max(1, (now - next_report_ns) // 1_000_000_000 + 1)
                if not args.quiet:
                    if last is None:
                        print(f"t={(now - start_ns) * 1e-9:6.1f}s  waiting for estimates on {service}")
                    else:
                        mean_us = window_lat_sum / window_n / 1e3 if window_n else float("nan")
                        conv = " converging" if last.flags & ESTIMATE_CONVERGING else ""
                        print(
                            f"t={(now - start_ns) * 1e-9:6.1f}s seq={last.seq} "
                            f"f_ex={last.f_ex_n:12.6g} N v={last.v_mps:10.4g} m/s "
                            f"latency last={latencies[-1] / 1e3:8.1f} us "
                            f"mean={mean_us:8.1f} us max={window_lat_max / 1e3:8.1f} us "
                            f"({window_n}/s){conv}",
                            flush=True,
                        )
                window_n = window_lat_sum = window_lat_max = 0
    finally:
        if record:
            record.close()

    lat = sorted(latencies)
    seq_range = f"seq {first_seq}..{last_seq}" if received else "no samples"
    print(
        f"summary: received {received} estimates ({seq_range}), lost {lost}; latency "
        f"p50 {percentile(lat, 50) / 1e3:.1f} us, p99 {percentile(lat, 99) / 1e3:.1f} us, "
        f"max {(lat[-1] if lat else 0) / 1e3:.1f} us",
        file=sys.stderr,
        flush=True,
    )
    del listener, subscriber, node
    return 0


if __name__ == "__main__":
    sys.exit(main())
