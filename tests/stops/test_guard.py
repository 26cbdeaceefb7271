"""The stop guard: messages into the latch, and silent interlocks applying their stop."""

from __future__ import annotations

import pytest

from supervisor.stops import envelope as env
from supervisor.stops.guard import MAX_EVENTS, InterlockConfig, StopGuard
from supervisor.stops.latch import DRONE, FLEET, HOLD, LAND, Release, Scope, Stop

KEY = bytes(range(32))
NOW = 1_700_000_000_000_000_000
MS = 1_000_000


def guard(interlocks: list[InterlockConfig] | None = None) -> StopGuard:
    principals = {
        "alice": env.Principal("alice", (KEY,)),
        "door": env.Principal("door", (KEY[::-1],), may_release=False),
    }
    return StopGuard(env.Verifier(principals), interlocks or [], now_ns=0)


def heartbeat(seq: int, tripped: bool = False, wall: int = NOW) -> tuple[bytes, str]:
    hb = env.Heartbeat("door", Scope(FLEET), LAND, 300 * MS, tripped, seq, wall)
    key = env.heartbeat_key("door")
    return env.seal(env.heartbeat_body(hb), KEY[::-1], key), key


def release(seq: int, wall: int) -> bytes:
    r = Release(Scope(FLEET), "reset", "alice", wall)
    return env.seal(env.release_body(r, seq), KEY, env.RELEASE_KEY)


def test_stop_then_forged_release_then_release() -> None:
    g = guard()
    s = Stop("s1", Scope(FLEET), HOLD, "drill", "alice", NOW)
    assert isinstance(g.on_stop(env.seal(env.stop_body(s, 1), KEY, env.STOP_KEY), NOW), Stop)
    forged = env.seal(env.release_body(Release(Scope(FLEET), "", "alice", NOW), 1), bytes(32),
                      env.RELEASE_KEY)  # fmt: skip
    assert isinstance(g.on_release(forged, 0, NOW + 1), env.Refused)
    assert len(g.latch) == 1 and g.refusals == {"release:bad_mac": 1}
    gone = g.on_release(release(2, NOW + 2), 0, NOW + 3)
    assert isinstance(gone, list) and [x.stop_id for x in gone] == ["s1"]
    assert len(g.latch) == 0
    kinds = [e.kind for e in g.drain_events()]
    assert kinds == ["stop", "refused", "release"]


def test_a_configured_interlock_that_never_speaks_stops_after_its_timeout() -> None:
    g = guard([InterlockConfig("door", Scope(FLEET), HOLD, 300 * MS)])
    assert g.poll(300 * MS, NOW) == []  # at the timeout: not yet
    stops = g.poll(300 * MS + 1, NOW)
    assert len(stops) == 1 and stops[0].reason == "interlock door: heartbeat silent"
    assert g.poll(400 * MS, NOW + 1) == []  # latched once


def test_a_learned_interlock_silent_past_its_timeout_applies_its_stop() -> None:
    g = guard()
    payload, key = heartbeat(1)
    g.on_heartbeat(payload, key, 0, NOW)
    assert g.poll(299 * MS, NOW) == [] and len(g.latch) == 0
    stops = g.poll(301 * MS, NOW + 301 * MS)
    assert [s.action for s in stops] == [LAND]
    # the heartbeat comes back: still latched (a reset is an explicit act)
    payload, key = heartbeat(2, wall=NOW + 400 * MS)
    g.on_heartbeat(payload, key, 400 * MS, NOW + 400 * MS)
    assert g.poll(500 * MS, NOW + 500 * MS) == [] and len(g.latch) == 1
    # released while the interlock speaks: gone, and stays gone while it speaks
    g.on_release(release(1, NOW + 600 * MS), 600 * MS, NOW + 600 * MS)
    assert len(g.latch) == 0
    payload, key = heartbeat(3, wall=NOW + 650 * MS)
    g.on_heartbeat(payload, key, 650 * MS, NOW + 650 * MS)
    assert g.poll(700 * MS, NOW + 700 * MS) == [] and len(g.latch) == 0


def test_a_tripped_heartbeat_latches_and_relatches_after_a_release() -> None:
    g = guard()
    payload, key = heartbeat(1, tripped=True)
    g.on_heartbeat(payload, key, 0, NOW)
    assert len(g.latch) == 1
    g.on_release(release(1, NOW + 1), 1, NOW + 1)
    assert len(g.latch) == 0
    payload, key = heartbeat(2, tripped=True, wall=NOW + 2)
    g.on_heartbeat(payload, key, 2, NOW + 2)
    assert len(g.latch) == 1  # still tripped: the stop is back


def test_a_silent_learned_interlock_is_forgotten_once_its_scope_is_released() -> None:
    g = guard()
    payload, key = heartbeat(1)
    g.on_heartbeat(payload, key, 0, NOW)
    g.poll(301 * MS, NOW + 301 * MS)
    g.on_release(release(1, NOW + 400 * MS), 400 * MS, NOW + 400 * MS)
    assert g.poll(500 * MS, NOW + 500 * MS) == [] and "door" not in g.watches


def test_a_stop_from_a_clock_ahead_is_ordered_at_its_arrival() -> None:
    g = guard()
    ahead = Stop("ahead", Scope(FLEET), HOLD, "skewed clock", "alice", NOW + 5 * 10**9)
    latched = g.on_stop(env.seal(env.stop_body(ahead, 1), KEY, env.STOP_KEY), NOW)
    assert isinstance(latched, Stop) and latched.stamp_ns == NOW
    g.on_release(release(1, NOW + 1), 0, NOW + 1)  # issued after it arrived: releases it
    assert len(g.latch) == 0


# Found by mutation testing (the tests below): the event log and the refusal counters were
# checked only for one forged release, `status()` and `adopt()` not at all; a configured
# interlock could have been treated as learned, a fresh learned one forgotten at a release,
# `poll` could have stopped at the first interlock, and an interlock's stop named nobody.

GATE_KEY = bytes(range(100, 132))


def guard3(interlocks: list[InterlockConfig] | None = None, **kw: int) -> StopGuard:
    principals = {
        "alice": env.Principal("alice", (KEY,)),
        "door": env.Principal("door", (KEY[::-1],), may_release=False),
        "gate": env.Principal("gate", (GATE_KEY,), may_release=False),
    }
    return StopGuard(env.Verifier(principals), interlocks or [], **kw)


def gate_heartbeat(seq: int, wall: int, tripped: bool = False) -> tuple[bytes, str]:
    hb = env.Heartbeat("gate", Scope(DRONE, "d1"), HOLD, 300 * MS, tripped, seq, wall)
    key = env.heartbeat_key("gate")
    return env.seal(env.heartbeat_body(hb), GATE_KEY, key), key


def sealed_stop(sid: str, seq: int, key: bytes = KEY) -> bytes:
    s = Stop(sid, Scope(FLEET), HOLD, "drill", "alice", NOW)
    return env.seal(env.stop_body(s, seq), key, env.STOP_KEY)


def test_every_message_leaves_an_event_stamped_with_the_receivers_clock() -> None:
    g = guard3()
    forged_stop = g.on_stop(sealed_stop("x", 1, key=bytes(32)), NOW + 1)
    assert isinstance(forged_stop, env.Refused) and forged_stop.reason == env.BAD_MAC
    stop = g.on_stop(sealed_stop("s1", 2), NOW + 2)
    assert isinstance(stop, Stop)
    bad_hb = env.seal(env.heartbeat_body(env.Heartbeat("door", Scope(FLEET), LAND, 300 * MS,
                      False, 1, NOW)), bytes(32), env.heartbeat_key("door"))  # fmt: skip
    refused_hb = g.on_heartbeat(bad_hb, env.heartbeat_key("door"), 0, NOW + 3)
    assert isinstance(refused_hb, env.Refused)
    forged = env.seal(env.release_body(Release(Scope(FLEET), "", "alice", NOW + 4), 1),
                      bytes(32), env.RELEASE_KEY)  # fmt: skip
    forged_release = g.on_release(forged, 0, NOW + 4)
    assert isinstance(forged_release, env.Refused)
    gone = g.on_release(release(1, NOW + 4), 0, NOW + 4)
    assert isinstance(gone, list) and gone == [stop]
    payload, key = heartbeat(2, tripped=True, wall=NOW + 5)
    g.on_heartbeat(payload, key, 5, NOW + 5)
    events = g.drain_events()
    assert g.drain_events() == []
    assert [(e.kind, e.stamp_ns, e.message) for e in events] == [
        ("refused", NOW + 1, "stop"),
        ("stop", NOW + 2, ""),
        ("refused", NOW + 3, "heartbeat"),
        ("refused", NOW + 4, "release"),
        ("release", NOW + 4, ""),
        ("stop", NOW + 5, ""),
    ]
    assert events[0].refused == forged_stop and events[2].refused == refused_hb
    assert events[3].refused == forged_release
    assert events[1].stop == stop
    r = events[4].release
    assert r is not None and r.scope == Scope(FLEET) and r.operator_id == "alice"
    assert events[4].released == (stop,)
    tripped = events[5].stop
    assert tripped is not None and tripped.stop_id == f"door@{NOW + 5}"
    assert (tripped.operator_id, tripped.reason, tripped.stamp_ns) == (
        "door",
        "interlock door: tripped",
        NOW + 5,
    )
    assert (tripped.scope, tripped.action) == (Scope(FLEET), LAND)


def test_refusals_are_counted_per_message_and_reason() -> None:
    g = guard3()
    for seq in (1, 2, 3):
        g.on_stop(sealed_stop("x", seq, key=bytes(32)), NOW)
    g.on_release(env.seal(env.release_body(Release(Scope(FLEET), "", "door", NOW), 1),
                 KEY[::-1], env.RELEASE_KEY), 0, NOW)  # fmt: skip
    assert g.refusals == {"stop:bad_mac": 3, "release:unauthorized": 1}


def test_the_event_log_keeps_the_newest_events() -> None:
    g = guard3()
    for i in range(MAX_EVENTS + 10):
        g.on_stop(sealed_stop("x", i, key=bytes(32)), NOW + i)
    events = g.drain_events()
    assert len(events) == MAX_EVENTS
    assert events[-1].stamp_ns == NOW + MAX_EVENTS + 9 and events[0].stamp_ns == NOW + 10


def test_the_watch_of_a_configured_interlock_starts_with_the_guard() -> None:
    g = guard3([InterlockConfig("door", Scope(FLEET), HOLD, 300 * MS)])  # now_ns: 0
    assert g.poll(300 * MS, NOW) == []
    assert len(g.poll(300 * MS + 1, NOW)) == 1


def test_a_configured_interlock_stays_configured_after_it_speaks() -> None:
    """Released while silent, a configured interlock is not forgotten (only a learned one is):
    its stop comes back, also after it has spoken once."""
    g = guard3([InterlockConfig("door", Scope(FLEET), LAND, 300 * MS)], now_ns=0)
    payload, key = heartbeat(1, wall=NOW)
    g.on_heartbeat(payload, key, 100 * MS, NOW)
    assert g.poll(400 * MS, NOW + 400 * MS) == []
    assert len(g.poll(401 * MS, NOW + 401 * MS)) == 1
    g.on_release(release(1, NOW + 500 * MS), 500 * MS, NOW + 500 * MS)
    assert len(g.latch) == 0 and "door" in g.watches
    back = g.poll(600 * MS, NOW + 600 * MS)
    assert [s.reason for s in back] == ["interlock door: heartbeat silent"]


@pytest.mark.parametrize("since_ms", [50, 300])  # well within, and exactly at, its timeout
def test_a_learned_interlock_released_while_it_speaks_is_not_forgotten(since_ms: int) -> None:
    g = guard3()
    payload, key = heartbeat(1, tripped=True, wall=NOW)
    g.on_heartbeat(payload, key, 1000 * MS, NOW)
    release_at = (1000 + since_ms) * MS
    g.on_release(release(1, NOW + release_at), release_at, NOW + release_at)
    assert len(g.latch) == 0 and "door" in g.watches
    back = g.poll(1301 * MS, NOW + 1301 * MS)  # silent now: its stop applies
    assert [s.reason for s in back] == ["interlock door: heartbeat silent"]


def test_poll_looks_at_every_interlock() -> None:
    """A fresh interlock, or a forgotten one, ahead of a silent one must not hide it."""
    g = guard3()
    payload, key = heartbeat(1, wall=NOW)
    g.on_heartbeat(payload, key, 0, NOW)
    payload, key = gate_heartbeat(1, NOW)
    g.on_heartbeat(payload, key, 0, NOW)
    assert list(g.watches) == ["door", "gate"]
    payload, key = heartbeat(2, wall=NOW + 250 * MS)
    g.on_heartbeat(payload, key, 250 * MS, NOW + 250 * MS)  # door fresh, gate silent at 301
    assert [s.operator_id for s in g.poll(301 * MS, NOW + 301 * MS)] == ["gate"]
    g.on_release(gate_release(2, NOW + 302 * MS), 302 * MS, NOW + 302 * MS)
    payload, key = gate_heartbeat(2, NOW + 500 * MS)
    g.on_heartbeat(payload, key, 500 * MS, NOW + 500 * MS)  # gate speaks again
    assert [s.operator_id for s in g.poll(551 * MS, NOW + 551 * MS)] == ["door"]
    g.on_release(release(3, NOW + 600 * MS), 600 * MS, NOW + 600 * MS)  # door silent: forgotten
    back = g.poll(801 * MS, NOW + 801 * MS)  # door dropped first, then gate is silent
    assert "door" not in g.watches and [s.operator_id for s in back] == ["gate"]


def gate_release(seq: int, wall: int) -> bytes:
    r = Release(Scope(DRONE, "d1"), "reset", "alice", wall)
    return env.seal(env.release_body(r, seq), KEY, env.RELEASE_KEY)


def test_status_lists_the_active_stops_refusals_and_interlocks() -> None:
    g = guard3([InterlockConfig("gate", Scope(DRONE, "d1"), HOLD, 300 * MS)], now_ns=0)
    g.on_stop(sealed_stop("s1", 1), NOW)
    g.on_stop(sealed_stop("x", 2, key=bytes(32)), NOW)
    payload, key = heartbeat(1, wall=NOW)
    g.on_heartbeat(payload, key, 0, NOW)
    assert g.status() == {
        "active": [
            {
                "stop_id": "s1",
                "scope": "fleet",
                "action": "hold",
                "operator_id": "alice",
                "reason": "drill",
                "stamp_ns": NOW,
            }
        ],
        "refusals": {"stop:bad_mac": 1},
        "interlocks": ["door", "gate"],
    }


def test_adopt_latches_stops_read_back_once() -> None:
    g = guard3()
    a = Stop("a", Scope(FLEET), HOLD, "kept", "alice", NOW - 10)
    b = Stop("b", Scope(DRONE, "d1"), LAND, "kept", "alice", NOW - 5)
    assert g.adopt([a, b], NOW) == 2
    assert g.adopt([a, b], NOW + 1) == 0
    assert [s.stop_id for s in g.latch.active()] == ["a", "b"]
    assert [(e.kind, e.stamp_ns, e.stop) for e in g.drain_events()] == [
        ("stop", NOW, a),
        ("stop", NOW, b),
    ]
