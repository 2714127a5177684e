#!/usr/bin/env python3
"""A wave farm's dashboard: the estimate batches of a farm daemon, summarised per WEC.

Subscribes to ``wec/farm/estimate/{ekf|kf}`` of the deployment with iceoryx2 prefix
``--prefix`` (a ``wec-estimator --wake farm``: one batch of every WEC's estimate per sensor
batch; ``messages/README.md``, "Farm batches"), with the ``wec_client`` package beside this
file, and every ``--period`` seconds prints one line per WEC: estimates in the period, mean
latency (this process's CLOCK_MONOTONIC at the batch's receipt minus the sensor sample's
``sensor_send_time_ns``), the last f_ex and v, and the seq numbers lost so far; then one line
for the farm. ``--max-rows`` bounds the per-WEC lines of a large farm.

    python farm_dashboard.py --prefix wec_ --filter ekf --duration 10

Prints ``ready: ...`` on stderr once subscribed; exits 0 after ``--duration`` seconds or on
SIGINT / SIGTERM, with a ``summary:`` line on stderr; 1 if it cannot subscribe.
"""

import argparse
import os
import signal
import sys
from typing import Dict, List, Optional

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # wec_client without installing
from wec_client import (  # noqa: E402
    DEFAULT_PREFIX,
    WAIT_SLICE_S,
    Deployment,
    WecClientError,
    farm_estimate_service,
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
    p.add_argument("--filter", choices=["ekf", "kf"], default="ekf", help="estimator (default ekf)")
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="stop after S seconds (default 0: until SIGINT/SIGTERM)",
    )
    p.add_argument("--period", type=float, default=1.0, metavar="S", help="report every S seconds (default 1)")
    p.add_argument(
        "--max-rows", type=int, default=20, metavar="N", help="at most N per-WEC lines per report (default 20)"
    )
    args = p.parse_args(argv)
    if not args.period > 0:
        p.error("--period must be > 0")
    if args.duration < 0 or args.max_rows < 0:
        p.error("--duration and --max-rows must be >= 0")
    return args


class FarmStats:
    """Per-WEC counters in dense arrays, one slot per WEC id seen (batches of the same WECs in
    the same order, the usual case, reuse their slot indices)."""

    def __init__(self) -> None:
        self.slot: Dict[int, int] = {}
        self.ids = np.zeros(0, np.uint64)
        self.total = np.zeros(0, np.int64)
        self.count = np.zeros(0, np.int64)  # in the current period
        self.lat_sum_ns = np.zeros(0, np.float64)  # in the current period
        self.last_seq = np.zeros(0, np.uint64)
        self.lost = np.zeros(0, np.int64)
        self.f_ex = np.zeros(0, np.float64)
        self.v = np.zeros(0, np.float64)
        self.batches = 0
        self.period_batches = 0
        self._slots_of: Dict[bytes, np.ndarray] = {}

    def _slots(self, wec_ids: np.ndarray) -> np.ndarray:
        key = wec_ids.tobytes()
        slots = self._slots_of.get(key)
        if slots is None:
            new = [int(w) for w in dict.fromkeys(wec_ids.tolist()) if int(w) not in self.slot]
            if new:
                for w in new:
                    self.slot[w] = len(self.slot)
                grow = len(new)
                self.ids = np.concatenate([self.ids, np.array(new, np.uint64)])
                self.total, self.count, self.lost = (
                    np.concatenate([a, np.zeros(grow, np.int64)]) for a in (self.total, self.count, self.lost)
                )
                self.lat_sum_ns = np.concatenate([self.lat_sum_ns, np.zeros(grow)])
                self.f_ex, self.v = (np.concatenate([a, np.full(grow, np.nan)]) for a in (self.f_ex, self.v))
                self.last_seq = np.concatenate([self.last_seq, np.zeros(grow, np.uint64)])
            slots = np.array([self.slot[int(w)] for w in wec_ids.tolist()], np.int64)
            if len(self._slots_of) < 64:  # a few publishers' or threads' layouts
                self._slots_of[key] = slots
        return slots

    def add(self, batch: np.ndarray, receive_ns: int) -> None:
        self.batches += 1
        self.period_batches += 1
        if len(batch) == 0:
            return
        slots = self._slots(batch["wec_id"])
        seq = batch["seq"]
        seen = self.total[slots] > 0
        # seq numbers skipped since this WEC's last estimate (a later seq only)
        ahead = seen & (seq > self.last_seq[slots])
        gap = (seq[ahead] - self.last_seq[slots][ahead] - 1).astype(np.int64)
        np.add.at(self.lost, slots[ahead], gap)
        np.add.at(self.total, slots, 1)
        np.add.at(self.count, slots, 1)
        lat = receive_ns - batch["sensor_send_time_ns"].astype(np.float64)
        np.add.at(self.lat_sum_ns, slots, lat)
        self.last_seq[slots] = np.where(seen, np.maximum(self.last_seq[slots], seq), seq)
        self.f_ex[slots] = batch["f_ex_n"]
        self.v[slots] = batch["v_mps"]

    def report(self, t_s: float, period_s: float, max_rows: int) -> List[str]:
        lines = []
        order = np.argsort(self.ids, kind="stable")
        for i in order[:max_rows]:
            n = int(self.count[i])
            mean_us = self.lat_sum_ns[i] / n / 1e3 if n else float("nan")
            lines.append(
                f"  wec {int(self.ids[i]):5d}: {n:6d} est ({n / period_s:7.1f}/s) "
                f"latency mean {mean_us:9.1f} us  seq {int(self.last_seq[i]):9d}  "
                f"f_ex {self.f_ex[i]:12.6g} N  v {self.v[i]:10.4g} m/s  lost {int(self.lost[i])}"
            )
        if len(order) > max_rows:
            lines.append(f"  ... and {len(order) - max_rows} more WECs")
        n = int(self.count.sum())
        mean_us = float(self.lat_sum_ns.sum()) / n / 1e3 if n else float("nan")
        silent = int((self.count == 0).sum())
        lines.append(
            f"t={t_s:6.1f}s farm: {len(self.ids)} WECs ({silent} silent this period), "
            f"{self.period_batches} batches ({self.period_batches / period_s:.1f}/s), {n} estimates, "
            f"latency mean {mean_us:.1f} us, lost {int(self.lost.sum())}"
        )
        self.count[:] = 0
        self.lat_sum_ns[:] = 0
        self.period_batches = 0
        return lines


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    stop = False

    def request_stop(signum: int, _frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)

    try:
        service = farm_estimate_service(args.filter)
        deployment = Deployment(args.prefix, node_name="wec_py_farm_dashboard")
        stream = deployment.farm_estimates(args.filter)
    except (ValueError, WecClientError) as e:
        print(
            f"error: cannot subscribe to the farm's {args.filter} estimate batches with prefix "
            f"{args.prefix!r}: {e}",
            file=sys.stderr,
        )
        return 1
    print(
        f"ready: subscribed to {service} (prefix {args.prefix!r}, iceoryx2 "
        f"{deployment.iceoryx2_version}), following {stream.tick}",
        file=sys.stderr,
        flush=True,
    )

    stats = FarmStats()
    period_ns = int(args.period * 1e9)
    start_ns = monotonic_ns()
    deadline_ns = start_ns + int(args.duration * 1e9) if args.duration > 0 else None
    next_report_ns = start_ns + period_ns
    with deployment:
        while not stop:
            now = monotonic_ns()
            if deadline_ns is not None and now >= deadline_ns:
                break
            # Sleeps on wec/tick/estimates, at most one wait slice and never past the next
            # report, so signals, the deadline and the reports stay on time.
            wake_ns = min(next_report_ns, deadline_ns) if deadline_ns is not None else next_report_ns
            stream.wait(max(0.0, min(WAIT_SLICE_S, (wake_ns - now) * 1e-9)))
            while True:
                batch = stream.receive()  # a copy; the shared-memory sample is released
                if batch is None:
                    break
                stats.add(batch, stream.last_receive_ns)
            now = monotonic_ns()
            if now >= next_report_ns:
                elapsed_s = (now - next_report_ns + period_ns) * 1e-9
                next_report_ns = now + period_ns
                if stats.batches == 0:
                    print(
                        f"t={(now - start_ns) * 1e-9:6.1f}s  waiting for estimate batches on {service} "
                        f"({stream.publisher_count} publisher(s))",
                        flush=True,
                    )
                else:
                    print("\n".join(stats.report((now - start_ns) * 1e-9, elapsed_s, args.max_rows)), flush=True)

    total = int(stats.total.sum())
    per_wec = f"{int(stats.total.min())}..{int(stats.total.max())} per WEC" if len(stats.ids) else "none"
    print(
        f"summary: received {stats.batches} batches, {total} estimates of {len(stats.ids)} WECs "
        f"({per_wec}), lost {int(stats.lost.sum())}",
        file=sys.stderr,
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
