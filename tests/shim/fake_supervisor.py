"""A stand-in supervisor for the shim tests: sealed limited commands at a fixed rate.

Uses only zenoh and `supervisor.shim.envelope`, as the real service does. Run as a script:

    python tests/shim/fake_supervisor.py --connect tcp/127.0.0.1:7447 --drone d1=/path/d1.key

It prints `ready` once its session is open, then publishes every 1/rate s for each drone a
limited command (and every tenth period the caps), until killed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import zenoh

from supervisor.shim import envelope as env


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--drone", action="append", required=True, help="ID=KEYFILE")
    parser.add_argument("--supervisor-id", default="fake")
    parser.add_argument("--rate-hz", type=float, default=50.0)
    parser.add_argument("--velocity", type=float, nargs=3, default=[1.0, 0.5, 0.0])
    parser.add_argument("--yaw-rate", type=float, default=0.2)
    parser.add_argument("--cap", type=float, default=3.0, help="cap_mps in the commands")
    parser.add_argument("--caps-cap", type=float, default=None, help="cap_mps in the caps")
    args = parser.parse_args()
    drones = {}
    for spec in args.drone:
        drone_id, _, path = spec.partition("=")
        drones[drone_id] = bytes.fromhex(Path(path).read_text().strip())
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    with zenoh.open(conf) as session:
        pubs = {
            d: (
                session.declare_publisher(env.key_expression(d, env.KIND_LIMITED)),
                session.declare_publisher(env.key_expression(d, env.KIND_CAPS)),
            )
            for d in drones
        }
        print("ready", flush=True)
        period_s = 1.0 / args.rate_hz
        seq = 0
        next_t = time.monotonic()
        while True:
            seq += 1
            now_ns = time.time_ns()
            for d, key in drones.items():
                fields = {
                    "drone_id": d,
                    "supervisor_id": args.supervisor_id,
                    "seq": seq,
                    "stamp_ns": now_ns,
                    "cmd_stamp_ns": now_ns - 2_000_000,
                    "velocity_mps": list(args.velocity),
                    "yaw_rate_rps": args.yaw_rate,
                    "cap_mps": args.cap,
                    "binding": "force",
                    "reason": "fake supervisor",
                }
                pubs[d][0].put(env.seal(fields, key))
                if args.caps_cap is not None and seq % 10 == 1:
                    caps = dict(fields, cap_mps=args.caps_cap, caps_mps={"force": args.caps_cap})
                    for name in ("velocity_mps", "yaw_rate_rps", "cmd_stamp_ns"):
                        caps.pop(name)
                    pubs[d][1].put(env.seal_caps(caps, key))
            next_t += period_s
            time.sleep(max(0.0, next_t - time.monotonic()))


if __name__ == "__main__":
    sys.exit(main())
