#!/usr/bin/env python3
"""A controller's subscription to one WEC's estimates, in Python over iceoryx2 0.10.0.

Subscribes to ``wec/{id}/estimate/{ekf|kf}`` of the deployment with iceoryx2 prefix ``--prefix``
(with the ``wec_client`` package beside this file), prints f_ex, v and the end-to-end latency
(this process's CLOCK_MONOTONIC at receipt minus the sensor sample's send time) once per second,
and with ``--record FILE`` writes every estimate it received to CSV with the columns of
``wec-record --topic estimate``:

    t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq

(``t_s`` = the sample time in exact decimal seconds; floats in Rust's ``{}`` format, so the files
are textually identical to the Rust recorder's and parse back to the same bits).

    pip install ./examples/python       # or: pip install -r requirements.txt; see README.md
    python controller.py --prefix wec_ --wec 0 --filter ekf --duration 10 --record est.csv

Prints ``ready: ...`` on stderr once subscribed; exits 0 after ``--duration`` seconds or on
SIGINT / SIGTERM, with a summary (samples, lost, latency percentiles) on stderr; 1 if it cannot
subscribe.
"""

import argparse
import ctypes
import os
import signal
import sys
from array import array
from typing import List, Optional, Sequence

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # wec_client without installing
from wec_client import (  # noqa: E402
    DEFAULT_PREFIX,
    ESTIMATE_CONVERGING,
    WAIT_SLICE_S,
    Deployment,
    Estimate,
    EstimateCsvWriter,
    WecClientError,
    estimate_service,
    monotonic_ns,
)


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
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


def percentile(sorted_values: Sequence[int], p: float) -> int:
    if not sorted_values:
        return 0
    i = min(len(sorted_values) - 1, int(round(p / 100.0 * (len(sorted_values) - 1))))
    return sorted_values[i]


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    stop = False

    def request_stop(signum: int, _frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)

    try:
        service = estimate_service(args.wec, args.filter)
        deployment = Deployment(args.prefix, node_name="wec_py_controller")
        stream = deployment.estimates(args.wec, args.filter)
    except (ValueError, WecClientError) as e:
        print(
            f"error: cannot subscribe to WEC {args.wec}'s {args.filter} estimates with prefix "
            f"{args.prefix!r}: {e}",
            file=sys.stderr,
        )
        return 1

    record = EstimateCsvWriter(args.record) if args.record else None
    print(
        f"ready: subscribed to {service} (prefix {args.prefix!r}, iceoryx2 "
        f"{deployment.iceoryx2_version}, payload {Estimate.type_name()} "
        f"{ctypes.sizeof(Estimate)} bytes)",
        file=sys.stderr,
        flush=True,
    )

    start_ns = monotonic_ns()
    deadline_ns = start_ns + int(args.duration * 1e9) if args.duration > 0 else None
    next_report_ns = start_ns + 1_000_000_000
    latencies = array("q")  # ns, every received estimate
    lost = 0
    first_seq = last_seq = None
    last = None
    window_n = window_lat_sum = window_lat_max = 0

    with deployment:
        try:
            while not stop:
                now = monotonic_ns()
                if deadline_ns is not None and now >= deadline_ns:
                    break
                # Sleeps on the event service (the estimator notifies after every estimate), at
                # most one wait slice, so signals, the deadline and the reports stay on time.
                slice_s = WAIT_SLICE_S
                if deadline_ns is not None:
                    slice_s = min(slice_s, (deadline_ns - now) * 1e-9)
                stream.wait(slice_s)
                while True:
                    est = stream.receive()  # a copy; the shared-memory slot is already released
                    if est is None:
                        break
                    latency = stream.last_receive_ns - est.sensor_send_time_ns
                    latencies.append(latency)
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
                        record.write(est)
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

    received = len(latencies)
    lat = sorted(latencies)
    seq_range = f"seq {first_seq}..{last_seq}" if received else "no samples"
    print(
        f"summary: received {received} estimates ({seq_range}), lost {lost}; latency "
        f"p50 {percentile(lat, 50) / 1e3:.1f} us, p99 {percentile(lat, 99) / 1e3:.1f} us, "
        f"max {(lat[-1] if lat else 0) / 1e3:.1f} us",
        file=sys.stderr,
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
