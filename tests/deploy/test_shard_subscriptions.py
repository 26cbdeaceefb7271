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
