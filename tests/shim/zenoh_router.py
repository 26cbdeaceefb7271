"""A zenoh router in its own process, for tests that kill a router: `python zenoh_router.py PORT`.

Listens on tcp/127.0.0.1:PORT with multicast scouting off, prints `ready`, and runs until killed.
"""

from __future__ import annotations

import json
import signal
import sys
import threading

import zenoh


def main() -> int:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{int(sys.argv[1])}"]))
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(conf):
        print("ready", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
