"""A stand-in consumer of the fleet's outputs, as an operator's dashboard is: one client session
subscribed to every drone's limited commands and caps, with direct callbacks that count them.

    python tests/faults/consumer.py --connect tcp/127.0.0.1:7447

Its link is opened with a small receive buffer (`#so_rcvbuf=4096`), so that once it stops
reading (the tests freeze it with SIGSTOP), the supervisor's side of that link fills within a
fraction of a second, not after the kernel's default buffers took minutes of the fleet's
traffic. Prints `ready` once subscribed; on SIGTERM, one JSON line of what it received.
"""

from __future__ import annotations

import argparse
import json
import signal
import threading

import zenoh


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    args = parser.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda s, f: stop.set())
    counts = {"cmd_vel_limited": 0, "caps": 0}

    def count(sample: zenoh.Sample) -> None:
        counts[str(sample.key_expr).rsplit("/", 1)[-1]] += 1

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect + "#so_rcvbuf=4096"]))
    with zenoh.open(conf) as session:
        subs = [
            session.declare_subscriber(
                f"fleetsafe/drone/*/{kind}", zenoh.handlers.Callback(count, indirect=False)
            )
            for kind in counts
        ]
        print("ready", flush=True)
        stop.wait()
        for sub in subs:
            sub.undeclare()
    print(json.dumps(counts), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
