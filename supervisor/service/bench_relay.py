"""The bench's baseline: a bare zenoh relay, cmd_vel → cmd_vel_limited, no logic at all.

    python -m supervisor.service.bench_relay --listen tcp/127.0.0.1:PORT

Same session setup (peer, loopback, no scouting), the same callback-to-thread pattern and the
same output path as the supervisor (`Session.put` with each drone's `cmd_vel_limited` key as a
string, congestion control DROP), so the difference is the supervisor's work.
"""

from __future__ import annotations

import argparse
import threading
from collections import deque

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.signals import stop_event_on_signals
from supervisor.service.transport import Put
from supervisor.service.zenoh_transport import string_key_put, zenoh_config
from supervisor.wire import keys


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    args = p.parse_args()
    stop = stop_event_on_signals()
    inbox: deque[tuple[str, bytes]] = deque()
    ready = threading.Event()
    conf = zenoh_config(ZenohConfig(listen=(args.listen,)))
    with zenoh.open(conf) as session:
        puts: dict[str, Put] = {}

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
                    put = puts.get(drone)
                    if put is None:
                        put = puts[drone] = string_key_put(session, keys.cmd_vel_limited(drone))
                    put(payload)

        sub = session.declare_subscriber(
            keys.ALL_COMMANDS, zenoh.handlers.Callback(on_cmd, indirect=False)
        )
        worker = threading.Thread(target=loop, daemon=True)
        worker.start()
        print("relay ready", flush=True)
        stop.wait()
        worker.join(2.0)
        sub.undeclare()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
