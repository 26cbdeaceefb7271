"""The bench's baseline: a bare zenoh relay, cmd_vel → cmd_vel_limited, no logic at all.

    python -m supervisor.service.bench_relay --listen tcp/127.0.0.1:PORT --drones N

It talks through the service's own `ZenohTransport`, set up as the supervisor sets it up: the
same session configuration, the drones' command keys declared (`expect`), the commands through
the same ring, drained by one thread that republishes what it takes (as the supervisor's loop
thread polls its rings and publishes), and one declared publisher per drone's
`cmd_vel_limited` key. So the difference
between the two is the supervisor's work, not the transport's.
"""

from __future__ import annotations

import argparse
import threading
import time

from supervisor.service.config import ZenohConfig
from supervisor.service.signals import stop_event_on_signals, wait_for_stop
from supervisor.service.supervisor import POLL_IDLE_S, ring_size
from supervisor.service.transport import Put
from supervisor.service.zenoh_transport import ZenohTransport
from supervisor.wire import keys


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--drones", type=int, required=True, help="drones b0 … b<N-1>")
    p.add_argument(
        "--ring",
        type=int,
        default=-1,
        help="input ring size (default as the supervisor; 0: direct callbacks)",
    )
    args = p.parse_args()
    stop = stop_event_on_signals()
    transport = ZenohTransport(ZenohConfig(listen=(args.listen,)))
    try:
        ids = [f"b{i}" for i in range(args.drones)]
        # every key the drones publish on, as the supervisor declares them (poses included:
        # they reach this session too, subscribed or not)
        transport.expect([k for d in ids for k in (keys.pose(d), keys.cmd_vel(d))])
        transport.expect([keys.detections("bench-cam")])
        puts: dict[str, Put] = {d: transport.publisher(keys.cmd_vel_limited(d)) for d in ids}

        def on_cmd(key: str, payload: bytes) -> None:
            put = puts.get(keys.drone_id_of(key) or "")
            if put is not None:
                put(payload)

        def loop() -> None:
            while not stop.is_set():
                if not transport.poll():
                    time.sleep(POLL_IDLE_S)  # as the supervisor's loop when nothing waits

        ring = ring_size(args.drones) if args.ring < 0 else args.ring
        transport.subscribe(keys.ALL_COMMANDS, on_cmd, ring)
        worker = threading.Thread(target=loop, daemon=True)
        worker.start()
        print("relay ready", flush=True)
        wait_for_stop(stop)
        worker.join(2.0)
    finally:
        transport.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
