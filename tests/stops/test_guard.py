"""The stop guard: messages into the latch, and silent interlocks applying their stop."""

from __future__ import annotations

from supervisor.stops import envelope as env
from supervisor.stops.guard import InterlockConfig, StopGuard
from supervisor.stops.latch import FLEET, HOLD, LAND, Release, Scope, Stop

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
