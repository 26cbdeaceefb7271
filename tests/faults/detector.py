"""A stand-in person detector process: heartbeats (`persons: []`) on fleetsafe/detections/<id>.

    python tests/faults/detector.py --connect tcp/127.0.0.1:7447 --source cam-1 --rate-hz 10

Prints `ready` once its session is open; publishes until SIGTERM. The tests freeze it (SIGSTOP).
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time

import zenoh


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--source", default="cam-1")
    parser.add_argument("--rate-hz", type=float, default=10.0)
    args = parser.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda s, f: stop.set())
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    with zenoh.open(conf) as session:
        pub = session.declare_publisher(f"fleetsafe/detections/{args.source}")
        print("ready", flush=True)
        while not stop.wait(1.0 / args.rate_hz):
            pub.put(json.dumps({"stamp_ns": time.time_ns(), "persons": []}))
        pub.undeclare()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
