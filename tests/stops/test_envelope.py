"""Operator envelopes: forged, replayed, unauthorized, stale and malformed messages are refused."""

from __future__ import annotations

import json

from supervisor.shim import envelope as drone_env
from supervisor.stops import envelope as env
from supervisor.stops.latch import FLEET, HOLD, ZONE, Release, Scope, Stop

OP_KEY = bytes(range(32))
PANEL_KEY = bytes(range(1, 33))
DRONE_KEY = bytes(range(2, 34))
NOW = 1_700_000_000_000_000_000
POLY = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0))
FLEET_SCOPE = Scope(FLEET)


def verifier() -> env.Verifier:
    return env.Verifier(
        {
            "alice": env.Principal("alice", (OP_KEY,)),
            "panel": env.Principal("panel", (PANEL_KEY,), may_release=False),
        }
    )


def sealed_stop(
    scope: Scope = FLEET_SCOPE, key: bytes = OP_KEY, op: str = "alice", stamp: int = NOW
) -> bytes:
    s = Stop("s1", scope, HOLD, "person on the floor", op, stamp)
    return env.seal(env.stop_body(s, seq=1), key, env.STOP_KEY)


def sealed_release(seq: int = 1, key: bytes = OP_KEY, op: str = "alice", stamp: int = NOW) -> bytes:
    r = Release(Scope(FLEET), "clear", op, stamp)
    return env.seal(env.release_body(r, seq), key, env.RELEASE_KEY)


def test_a_sealed_stop_opens_with_its_zone_geometry() -> None:
    payload = sealed_stop(Scope(ZONE, "bay", POLY, (0.0, 2.5)))
    stop = verifier().open_stop(payload, NOW)
    assert isinstance(stop, Stop)
    assert stop.scope == Scope(ZONE, "bay", POLY) and stop.scope.polygon == POLY
    assert stop.scope.z_m == (0.0, 2.5) and stop.payload == payload
    assert stop.reason == "person on the floor" and stop.operator_id == "alice"


def test_stops_are_accepted_whatever_their_stamp() -> None:
    """Applying a stop is always safe: an old one (read back after a restart) and one from a
    clock ahead of ours are both accepted (the guard orders the latter at its arrival)."""
    v = verifier()
    assert isinstance(v.open_stop(sealed_stop(stamp=NOW - 3600 * 10**9), NOW), Stop)
    assert isinstance(v.open_stop(sealed_stop(stamp=NOW + 10**9), NOW), Stop)


def test_forged_and_tampered_messages_are_refused() -> None:
    v = verifier()
    forged = v.open_release(sealed_release(key=bytes(32)), NOW)
    assert isinstance(forged, env.Refused) and forged.reason == env.BAD_MAC
    obj = json.loads(sealed_release())
    obj["scope"] = {"kind": "drone", "target": "d1"}
    tampered = v.open_release(json.dumps(obj).encode(), NOW)
    assert isinstance(tampered, env.Refused) and tampered.reason == env.BAD_MAC
    del obj["mac"]
    missing = v.open_release(json.dumps(obj).encode(), NOW)
    assert isinstance(missing, env.Refused) and missing.reason == env.MISSING_MAC
    # a stop payload replayed on the release key does not verify (the key expression is sealed)
    on_wrong_key = v.open_release(sealed_stop(), NOW)
    assert isinstance(on_wrong_key, env.Refused) and on_wrong_key.reason == env.BAD_MAC


def test_a_drone_key_never_signs_an_operator_message() -> None:
    """Operator keys are apart from drone/supervisor keys: domain and key differ."""
    v = env.Verifier({"alice": env.Principal("alice", (DRONE_KEY,))})
    fields = {"type": "release", "scope": {"kind": "fleet"}, "reason": "", "operator_id": "alice",
              "seq": 1, "stamp_ns": NOW}  # fmt: skip
    mac = drone_env.compute_mac(fields, DRONE_KEY, "d1")
    refused = v.open_release(json.dumps({**fields, "mac": mac}).encode(), NOW)
    assert isinstance(refused, env.Refused) and refused.reason == env.BAD_MAC


def test_unknown_and_unauthorized_principals_cannot_release() -> None:
    v = verifier()
    unknown = v.open_release(sealed_release(op="mallory"), NOW)
    assert isinstance(unknown, env.Refused) and unknown.reason == env.UNKNOWN_OPERATOR
    panel = v.open_release(sealed_release(key=PANEL_KEY, op="panel"), NOW)
    assert isinstance(panel, env.Refused) and panel.reason == env.UNAUTHORIZED
    # ... but the panel may stop
    assert isinstance(v.open_stop(sealed_stop(key=PANEL_KEY, op="panel"), NOW), Stop)


def test_a_release_is_refused_when_replayed_stale_or_from_the_future() -> None:
    v = verifier()
    payload = sealed_release(seq=5)
    assert isinstance(v.open_release(payload, NOW), Release)
    replayed = v.open_release(payload, NOW + 1)
    assert isinstance(replayed, env.Refused) and replayed.reason == env.REPLAYED
    lower = v.open_release(sealed_release(seq=4, stamp=NOW + 2), NOW + 3)
    assert isinstance(lower, env.Refused) and lower.reason == env.REPLAYED
    assert isinstance(v.open_release(sealed_release(seq=6, stamp=NOW + 4), NOW + 5), Release)
    stale = verifier().open_release(payload, NOW + v.max_age_ns + 1)
    assert isinstance(stale, env.Refused) and stale.reason == env.STALE
    future = verifier().open_release(sealed_release(stamp=NOW + 10**9), NOW)
    assert isinstance(future, env.Refused) and future.reason == env.FUTURE


def test_malformed_messages_name_what_was_wrong() -> None:
    v = verifier()
    for payload, why in [
        (b"not json", env.MALFORMED),
        (b"[1]", env.MALFORMED),
        (b"x" * (env.MAX_PAYLOAD_BYTES + 1), env.MALFORMED),
        (b'{"operator_id": 3}', env.MALFORMED),
    ]:
        refused = v.open_stop(payload, NOW)
        assert isinstance(refused, env.Refused) and refused.reason == why
    body = env.stop_body(Stop("s", Scope(FLEET), HOLD, "", "alice", NOW), 1)
    body["scope"] = {"kind": "zone", "target": "z", "polygon": [[0, 0], [1, "x"], [1, 1]]}
    refused = v.open_stop(env.seal(body, OP_KEY, env.STOP_KEY), NOW)
    assert isinstance(refused, env.Refused) and "scope.polygon" in refused.detail
    body["scope"] = {"kind": "fleet"}
    body["action"] = "pause"
    refused = v.open_stop(env.seal(body, OP_KEY, env.STOP_KEY), NOW)
    assert isinstance(refused, env.Refused) and refused.detail == "member action"


def test_heartbeats_are_bound_to_their_key() -> None:
    v = verifier()
    hb = env.Heartbeat("panel", Scope(FLEET), HOLD, 500_000_000, False, 1, NOW)
    key = env.heartbeat_key("panel")
    opened = v.open_heartbeat(env.seal(env.heartbeat_body(hb), PANEL_KEY, key), key, NOW)
    assert opened == hb
    other = env.heartbeat_key("alice")
    refused = v.open_heartbeat(env.seal(env.heartbeat_body(hb), PANEL_KEY, other), other, NOW)
    assert isinstance(refused, env.Refused)
