"""A ring's pass in one call: `Inbox.push_many` stores what `push` stores, and ZenohTransport
hands a pass to a callback's `many` (real zenoh on loopback): the newest sample per key, in
arrival order, the others counted as superseded."""

from __future__ import annotations

import json
import time

import pytest
import zenoh

from supervisor.core.clock import ManualClock
from supervisor.service.config import ZenohConfig
from supervisor.service.inbox import Inbox, Inputs, Kind, RingCallback
from supervisor.service.process import free_port
from supervisor.service.zenoh_transport import ZenohTransport


class _TickingClock(ManualClock):
    """Each read 1 ns later: every stored item shows which read stamped it."""

    def now_ns(self) -> int:
        self.advance(1)
        return super().now_ns()


def _inputs() -> list[tuple[Kind, list[tuple[str, bytes]]]]:
    return [
        ("pose", [("k/a/pose", b"p1"), ("k/b/pose", b"p2"), ("k/a/pose", b"p3")]),
        ("cmd_vel", [("k/a/cmd", b"c1"), ("k/c/cmd", b"c2"), ("k/d/cmd", b"c3")]),
        ("detections", []),
        ("cmd_vel", [("k/e/cmd", b"c4"), ("k/a/cmd", b"c5")]),
    ]


@pytest.mark.parametrize("max_keys", [2, 4, 100])
def test_push_many_stores_what_push_stores(max_keys: int) -> None:
    one, many = Inbox(_TickingClock(0), max_keys), Inbox(_TickingClock(0), max_keys)
    for kind, inputs in _inputs():
        for key, payload in inputs:
            one.push(kind, key, payload)
        many.push_many(kind, inputs)
    assert many.drain() == one.drain()
    for name in ("received", "superseded", "dropped"):
        assert getattr(many, name) == getattr(one, name), name
    assert many.dropped == {2: 5, 4: 2, 100: 0}[max_keys]


def test_push_many_wakes_the_loop_only_when_it_stored_something() -> None:
    inbox = Inbox(ManualClock(0), max_keys=1)
    inbox.push_many("pose", [])
    assert not inbox._ready.is_set()
    inbox.push_many("pose", [("k/a", b"x")])
    assert inbox._ready.is_set()
    inbox.wait(0.0)  # clears the wake-up
    inbox.push_many("pose", [("k/b", b"y")])  # refused: max_keys pending
    assert not inbox._ready.is_set() and inbox.dropped == 1


def test_a_ring_callback_called_per_sample_uses_its_one() -> None:
    seen: list[tuple[str, bytes]] = []
    passes: list[Inputs] = []
    cb = RingCallback(lambda k, p: seen.append((k, p)), passes.append)
    cb("k", b"x")
    assert seen == [("k", b"x")] and passes == []


def _client(port: int) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def test_zenoh_rings_hand_each_pass_to_many_and_others_per_sample() -> None:
    port = free_port()
    transport = ZenohTransport(ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",)))
    passes: list[list[tuple[str, bytes]]] = []
    singles: list[tuple[str, bytes]] = []
    per_sample: list[tuple[str, bytes]] = []
    try:

        def one(key: str, payload: bytes) -> None:
            singles.append((key, payload))

        transport.subscribe("t/a/**", RingCallback(one, lambda ps: passes.append(list(ps))), 64)
        transport.subscribe("t/b/**", lambda k, p: per_sample.append((k, p)), 64)

        def failing(ps: Inputs) -> None:
            raise RuntimeError("a broken pass")

        transport.subscribe("t/c/**", RingCallback(one, failing), 64)
        with zenoh.open(_client(port)) as client:
            time.sleep(0.5)  # the subscriptions reach the client's router
            sent_a = [(f"t/a/{k % 3}", b"a%d" % k) for k in range(20)]
            for key, payload in sent_a:
                client.put(key, payload)
                client.put("t/c/x", b"lost")
                client.put("t/b/x", payload)
            client.put("t/b/end", b"end")
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and ("t/b/end", b"end") not in per_sample:
                transport.poll()
                time.sleep(0.01)
            transport.poll()
        superseded = transport.superseded
        # a pass hands on the newest sample per key, in arrival order; the rest are counted
        delivered = [x for p in passes for x in p]
        assert len(delivered) + superseded["t/a/**"] == len(sent_a)
        assert all(passes) and singles == []
        for p in passes:
            assert len({k for k, _ in p}) == len(p)
            assert p == sorted(p, key=sent_a.index)  # arrival order
        assert {k: v for k, v in delivered} == dict(sent_a)  # each key's last is its newest
        # a plain callback: per sample, the same rule
        assert len(per_sample) + superseded["t/b/**"] == len(sent_a) + 1
        assert per_sample[-2:] == [("t/b/x", sent_a[-1][1]), ("t/b/end", b"end")]
    finally:
        transport.close()
