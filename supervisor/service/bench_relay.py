"""The bench's baseline: a bare zenoh relay, cmd_vel → cmd_vel_limited, no logic at all.

    python -m supervisor.service.bench_relay --listen tcp/127.0.0.1:PORT

Same session setup (peer, loopback, no scouting), same callback-to-thread pattern and the same
per-drone declared publishers as the supervisor, so the difference is the supervisor's work.
"""

from __future__ import annotations

import argparse
import threading
from collections import deque

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.signals import stop_event_on_signals
from supervisor.service.zenoh_transport import zenoh_config
from supervisor.wire import keys
from supervisor.zenoh_session import open_session


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    args = p.parse_args()
    stop = stop_event_on_signals()
    inbox: deque[tuple[str, bytes]] = deque()
    ready = threading.Event()
    conf = zenoh_config(ZenohConfig(listen=(args.listen,)))
    with open_session(conf) as session:
        pubs: dict[str, zenoh.Publisher] = {}

        def on_cmd(sample: zenoh.Sample) -> None:
            inbox.append((str(sample.key_expr), sample.payload.to_bytes()))
            if not ready.is_set():
                ready.set()

        def loop() -> None:
            while not stop.is_set():
                ready.wait(0.02)
                ready.clear()
                while inbox:
                    key, payload = inbox.popleft()
                    drone = keys.drone_id_of(key) or ""
                    pub = pubs.get(drone)
                    if pub is None:
                        pub = pubs[drone] = session.declare_publisher(
                            keys.cmd_vel_limited(drone),
                            congestion_control=zenoh.CongestionControl.DROP,
                        )
                    pub.put(payload)

        sub = session.declare_subscriber(
            keys.ALL_COMMANDS, zenoh.handlers.Callback(on_cmd, indirect=False)
        )
        worker = threading.Thread(target=loop, daemon=True)
        worker.start()
        print("relay ready", flush=True)
        stop.wait()
        worker.join(2.0)
        sub.undeclare()
        for pub in pubs.values():
            pub.undeclare()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
