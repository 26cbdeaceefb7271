"""ShardSubscriptions on real zenoh sessions: only served drones' keys are subscribed, and the
subscriptions follow membership changes (after the handoff)."""

from __future__ import annotations

import json
import threading
import time

import zenoh

from supervisor.core.clock import ManualClock
from supervisor.deploy.membership import ShardMembership
from supervisor.deploy.shard_subscriptions import ShardSubscriptions
from supervisor.wire import keys
from tests.deploy.loopback import free_port, wait_for

DRONES = [f"d{i}" for i in range(12)]


def _conf(listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        c.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps([connect]))
    return c


def test_subscriptions_follow_the_shard():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    clock = ManualClock(0)
    m = ShardMembership("s1", DRONES, clock, handoff_s=0.1)
    got: set[str] = set()
    lock = threading.Lock()

    def on_input(key: str, payload: bytes) -> None:
        with lock:
            got.add(key)

    def heard() -> set[str | None]:
        with lock:
            return {keys.drone_id_of(k) for k in got}

    with zenoh.open(_conf(listen=endpoint)) as shard, zenoh.open(_conf(connect=endpoint)) as pub:
        subs = ShardSubscriptions(shard, m, clock)
        for d in DRONES:
            subs.add(d, keys.pose(d), on_input)
        subs.sync()
        assert subs.declared == len(DRONES)

        def publish_all() -> bool:
            for d in DRONES:
                pub.put(keys.pose(d), b"{}")
            time.sleep(0.05)
            return True

        assert wait_for(lambda: publish_all() and heard() == set(DRONES), 5.0)
        m.joined("s2", now_ns=0)
        mine = m.owned_ids()
        assert 0 < len(mine) < len(DRONES)
        subs.sync()  # still in the handoff: nothing undeclared yet
        assert subs.undeclared == 0
        clock.set(200_000_000)
        subs.sync()
        assert subs.undeclared == len(DRONES) - len(mine)
        time.sleep(0.3)  # let the undeclarations reach the publisher
        with lock:
            got.clear()
        for _ in range(5):
            publish_all()
        assert heard() == mine
        subs.close()


def test_ring_mode_delivers_the_newest_per_key_on_poll_and_follows_the_shard():
    """`fleetsafe shard`'s mode: nothing reaches the callback until the loop polls; then each
    served key's newest sample, poses before commands; a handoff undeclares without breaking
    a poll."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    clock = ManualClock(0)
    m = ShardMembership("s1", DRONES, clock, handoff_s=0.1)
    got: list[tuple[str, bytes]] = []

    def on_input(key: str, payload: bytes) -> None:
        got.append((key, payload))

    with zenoh.open(_conf(listen=endpoint)) as shard, zenoh.open(_conf(connect=endpoint)) as pub:
        subs = ShardSubscriptions(shard, m, clock, ring=4)
        for d in DRONES:
            subs.add(d, keys.cmd_vel(d), on_input)
            subs.add(d, keys.pose(d), on_input)
        subs.sync()
        assert subs.declared == 2 * len(DRONES)

        def probe() -> bool:
            pub.put(keys.cmd_vel("d0"), b"probe")
            time.sleep(0.05)
            subs.poll()
            return any(p == b"probe" for _, p in got)

        assert wait_for(probe, 5.0)
        time.sleep(0.1)
        subs.poll()
        got.clear()
        for n in range(3):  # three commands and a pose per drone, the pose last
            for d in DRONES:
                pub.put(keys.cmd_vel(d), b"c%d" % n)
        for d in DRONES:
            pub.put(keys.pose(d), b"p")
        time.sleep(0.3)
        assert got == []  # ring mode: only a poll delivers
        assert subs.poll() == 2 * len(DRONES)
        assert sorted(k for k, _ in got[: len(DRONES)]) == sorted(keys.pose(d) for d in DRONES)
        assert {k: p for k, p in got[len(DRONES) :]} == {keys.cmd_vel(d): b"c2" for d in DRONES}
        assert subs.superseded == {"cmd_vel": 2 * len(DRONES)}
        # a handoff: the lost drones' rings leave the poll before they are undeclared
        m.joined("s2", now_ns=0)
        mine = m.owned_ids()
        clock.set(200_000_000)
        subs.sync()
        assert subs.undeclared == 2 * (len(DRONES) - len(mine))
        time.sleep(0.3)
        got.clear()
        for d in DRONES:
            pub.put(keys.cmd_vel(d), b"after")
        time.sleep(0.3)
        subs.poll()
        assert {keys.drone_id_of(k) for k, _ in got} == mine
        subs.close()
        assert subs.poll() == 0  # closed: nothing left to poll
