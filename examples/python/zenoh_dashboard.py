#!/usr/bin/env python3
"""A control-room dashboard over Zenoh: a live per-WEC table of the estimates an exporting
`wec-gateway` carries, with nothing but the `eclipse-zenoh` package (no iceoryx2).

Each Zenoh sample is one frame (messages/README.md, "Frames over Zenoh"): a 16-byte header
(magic "WECF", frame version, payload version, type id, payload length), then the payload's
bytes as in memory (little-endian). Frames that are not `wec::Estimate.v1` are counted and
skipped.

    pip install eclipse-zenoh==1.10.2
    python3 examples/python/zenoh_dashboard.py --connect tcp/127.0.0.1:7447

Options: --key (default wec/*/estimate/ekf), --duration S (stop after S seconds; default:
until Ctrl-C), --interval S (table refresh, default 1). At the end it prints one line per WEC,
`wec=<id> received=<n> first_seq=<s> last_seq=<s> lost=<n> last=<seq>:<f_ex_n hex bits>`,
and a `rejected=<n>` line: what the tests compare with the Rust side.
"""

import argparse
import struct
import sys
import threading
import time

import zenoh

FRAME_MAGIC = 0x46434557  # b"WECF" little-endian
FRAME_VERSION = 1
HEADER = struct.Struct("<IHHII")  # magic, frame_version, payload_version, type_id, payload_len
ESTIMATE_TYPE_ID = 0xBA48816C  # FNV-1a 32 of "wec::Estimate"
ESTIMATE_VERSION = 1
# wec::Estimate.v1: 5 u64, 8 f64, 4 u32 = 120 bytes
ESTIMATE = struct.Struct("<5Q8d4I")
ESTIMATE_FIELDS = (
    "seq", "sample_time_ns", "sensor_send_time_ns", "receive_time_ns", "send_time_ns",
    "f_ex_n", "v_mps", "z_m", "var_f_ex_n2", "var_v_m2ps2", "var_z_m2", "innovation_m", "nis",
    "wec_id", "filter_kind", "flags", "_reserved",
)
assert HEADER.size == 16 and ESTIMATE.size == 120


def fnv1a32(data: bytes) -> int:
    h = 0x811C9DC5
    for b in data:
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return h


assert fnv1a32(b"wec::Estimate") == ESTIMATE_TYPE_ID


def decode_estimate(buf: bytes):
    """The Estimate of a frame as a dict, or None if the frame is not a valid Estimate v1."""
    if len(buf) < HEADER.size:
        return None
    magic, frame_version, payload_version, type_id, payload_len = HEADER.unpack_from(buf, 0)
    if magic != FRAME_MAGIC or frame_version != FRAME_VERSION:
        return None
    if len(buf) != HEADER.size + payload_len:
        return None
    if (type_id, payload_version, payload_len) != (ESTIMATE_TYPE_ID, ESTIMATE_VERSION, ESTIMATE.size):
        return None
    return dict(zip(ESTIMATE_FIELDS, ESTIMATE.unpack_from(buf, HEADER.size)))


class Board:
    """Per-WEC state, updated from Zenoh's callback thread."""

    def __init__(self):
        self.lock = threading.Lock()
        self.wecs = {}
        self.rejected = 0

    def on_sample(self, sample):
        est = decode_estimate(bytes(sample.payload.to_bytes()))
        with self.lock:
            if est is None:
                self.rejected += 1
                return
            w = self.wecs.get(est["wec_id"])
            if w is None:
                w = self.wecs[est["wec_id"]] = {
                    "received": 0, "first_seq": est["seq"], "lost": 0, "last": est,
                }
            elif est["seq"] > w["last"]["seq"] + 1:
                w["lost"] += est["seq"] - w["last"]["seq"] - 1
            w["received"] += 1
            w["last"] = est
            w["latency_us"] = (time.monotonic_ns() - est["send_time_ns"]) / 1e3

    def table(self) -> str:
        with self.lock:
            rows = [f"{'WEC':>5} {'received':>9} {'lost':>5} {'seq':>9} {'f_ex [N]':>12} "
                    f"{'v [m/s]':>9} {'z [m]':>9} {'flags':>5} {'age [us]':>9}"]
            for wec_id in sorted(self.wecs):
                w = self.wecs[wec_id]
                e = w["last"]
                rows.append(f"{wec_id:>5} {w['received']:>9} {w['lost']:>5} {e['seq']:>9} "
                            f"{e['f_ex_n']:>12.1f} {e['v_mps']:>9.4f} {e['z_m']:>9.4f} "
                            f"{e['flags']:>#5x} {w['latency_us']:>9.0f}")
            rows.append(f"rejected frames: {self.rejected}")
            return "\n".join(rows)

    def summary(self) -> str:
        with self.lock:
            lines = []
            for wec_id in sorted(self.wecs):
                w = self.wecs[wec_id]
                e = w["last"]
                bits = struct.unpack("<Q", struct.pack("<d", e["f_ex_n"]))[0]
                lines.append(f"wec={wec_id} received={w['received']} first_seq={w['first_seq']} "
                             f"last_seq={e['seq']} lost={w['lost']} last={e['seq']}:{bits:016x}")
            lines.append(f"rejected={self.rejected}")
            return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint of a gateway, e.g. tcp/127.0.0.1:7447 (repeatable)")
    ap.add_argument("--key", default="wec/*/estimate/ekf", help="key expression")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    ap.add_argument("--interval", type=float, default=1.0, help="table refresh, seconds")
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", "[" + ",".join(f'"{e}"' for e in args.connect) + "]")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    board = Board()
    tty = sys.stdout.isatty()
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(args.key, board.on_sample)
        print(f"dashboard subscribed to {args.key} via {args.connect}", file=sys.stderr, flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        try:
            while deadline is None or time.monotonic() < deadline:
                time.sleep(args.interval if deadline is None
                           else max(0.0, min(args.interval, deadline - time.monotonic())))
                table = board.table()
                if tty:
                    print("\x1b[H\x1b[2J" + table, flush=True)
                else:
                    print(table, file=sys.stderr, flush=True)
        except KeyboardInterrupt:
            pass
        sub.undeclare()
    print(board.summary(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
