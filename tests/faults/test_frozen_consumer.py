"""A consumer of the fleet's outputs that stops reading (an operator's dashboard frozen with
SIGSTOP, subscribed to every limited command and caps, directly on the supervisor's endpoint)
delays no drone: while its link is congested, zenoh drops what is published toward it
(the service's publishers are `CongestionControl.DROP`) and the supervisor's loop goes on
serving the fleet. A publisher that blocked on a congested link instead would stall every
drone's commands for zenoh's `wait_before_close` (5 s) and every shim would hover on its TTL.

Both sides of the consumer's link get small socket buffers (`#so_sndbuf` on the supervisor's
listening endpoint, `#so_rcvbuf` on the consumer's), so the link fills within about a second of
this fleet's traffic; the test checks that it did: the consumer missed much of what was
published while it was frozen.
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
import zenoh

from tests.deploy.loopback import Proc, client, free_port, wait_for
from tests.faults.rig import TTL_NS, DroneSide, status, write_fleet

DRONES = [f"d{i}" for i in range(1, 7)]
CONSUMER = Path(__file__).with_name("consumer.py")
BASELINE_S = 1.5
FROZEN_S = 4.0
MS = 1_000_000


def _published(session: zenoh.Session) -> int:
    published = status(session)["published"]
    return int(published["cmd_vel_limited"]) + int(published["caps"])


@pytest.mark.slow
def test_a_frozen_consumer_of_every_output_delays_no_drone(tmp_path: Path) -> None:
    fleet = write_fleet(tmp_path, DRONES, mode="peer")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sup = Proc(["-m", "supervisor.cli", "run", "--config", str(fleet),
                "--listen", endpoint + "#so_sndbuf=4096"], tmp_path / "supervisor.log")  # fmt: skip
    sup.next_line(lambda s: "ready" in s, 90.0)
    consumer = Proc([str(CONSUMER), "--connect", endpoint], tmp_path / "consumer.log")
    consumer.next_line(lambda s: s == "ready", 30.0)
    with zenoh.open(client(endpoint)) as session:
        time.sleep(0.5)  # the consumer's subscriptions reach the supervisor before any output
        side = DroneSide(session, tmp_path, DRONES).start()
        try:
            assert wait_for(lambda: all(len(side.accepted(d)) > 10 for d in DRONES), 20.0)
            t0 = time.monotonic_ns()
            time.sleep(BASELINE_S)
            published_before = _published(session)
            t1 = time.monotonic_ns()
            consumer.signal(signal.SIGSTOP)
            time.sleep(FROZEN_S / 2)
            published_mid = _published(session)  # the supervisor answers while it is frozen
            time.sleep(FROZEN_S / 2)
            t2 = time.monotonic_ns()
            published_frozen = _published(session) - published_before
            consumer.signal(signal.SIGCONT)
        finally:
            side.close()
        time.sleep(1.0)  # the consumer reads what its link still held
        # (the watchdog's hovers go on: what was published is read just before it stops)
        published_total = _published(session)
        consumer.signal(signal.SIGTERM)
    received = json.loads(consumer.next_line(lambda s: s.startswith("{"), 30.0))
    consumer.stop()
    sup.stop()
    missed = published_total - received["cmd_vel_limited"] - received["caps"]
    baseline_ms = max(side.uncommanded_ns(d, t0, t1) for d in DRONES) / MS
    frozen_ms = {d: side.uncommanded_ns(d, t1, t2) / MS for d in DRONES}
    print(
        f"\nfrozen consumer: {published_frozen} outputs published in its {FROZEN_S:.0f} s, "
        f"{missed} of {published_total} never reached it; longest a drone waited for its "
        f"limited command: {baseline_ms:.0f} ms before, {max(frozen_ms.values()):.0f} ms while "
        f"it was frozen (TTL {TTL_NS / MS:.0f} ms)"
    )
    # no drone was left uncommanded for as long as its shim's TTL: none hovered for it
    assert all(ms < TTL_NS / MS for ms in frozen_ms.values()), frozen_ms
    assert published_mid > published_before
    # the link was congested, and zenoh shed the consumer's share rather than wait for it
    assert missed >= published_frozen // 4, (missed, published_frozen)
