"""Operator envelopes (supervisor/stops/envelope.py): what each refusal says and to whom it is
attributed, the scopes a stop or a release can carry, the edges of the freshness window and of
the replay record, key rotation, and the exact bytes that are signed.

Found by mutation testing (docs/mutation.md, "the stop envelope, the audit and the remaining
core modules"): every test here fails on at least one mutant of the module that the older tests
in tests/stops let through.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
from typing import Any

from supervisor.stops import envelope as env
from supervisor.stops.latch import DRONE, FLEET, HOLD, LAND, ZONE, Release, Scope, Stop

OP_KEY = bytes(range(32))
OLD_KEY = bytes(range(5, 37))
PANEL_KEY = bytes(range(1, 33))
NOW = 1_700_000_000_000_000_000
POLY = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0))
MS = 1_000_000


def verifier() -> env.Verifier:
    return env.Verifier(
        {
            "alice": env.Principal("alice", (OP_KEY, OLD_KEY)),  # current key first
            "panel": env.Principal("panel", (PANEL_KEY,), may_release=False),
        }
    )


def stop_fields(**over: Any) -> dict[str, Any]:
    body = env.stop_body(Stop("s1", Scope(FLEET), HOLD, "person on the floor", "alice", NOW), 1)
    body.update(over)
    return body


def release_fields(**over: Any) -> dict[str, Any]:
    body = env.release_body(Release(Scope(FLEET), "clear", "alice", NOW), 1)
    body.update(over)
    return body


def open_stop(body: dict[str, Any], key: bytes = OP_KEY) -> Stop | env.Refused:
    return verifier().open_stop(env.seal(body, key, env.STOP_KEY), NOW)


def open_release(body: dict[str, Any], v: env.Verifier | None = None) -> Release | env.Refused:
    return (v or verifier()).open_release(env.seal(body, OP_KEY, env.RELEASE_KEY), NOW)


def heartbeat_fields(**over: Any) -> dict[str, Any]:
    hb = env.Heartbeat("panel", Scope(FLEET), HOLD, 500 * MS, False, 1, NOW)
    body = env.heartbeat_body(hb)
    body.update(over)
    return body


def open_heartbeat(body: dict[str, Any]) -> env.Heartbeat | env.Refused:
    key = env.heartbeat_key("panel")
    return verifier().open_heartbeat(env.seal(body, PANEL_KEY, key), key, NOW)


def raw(obj: dict[str, Any]) -> bytes:
    return json.dumps(obj).encode()


# --- what is signed -------------------------------------------------------------------------


def test_the_mac_is_hmac_sha256_over_the_domain_the_key_expression_and_the_canonical_body() -> None:
    """The wire format a third-party signer (an interlock panel) must reproduce, by hand."""
    body = stop_fields()
    payload = env.seal(body, OP_KEY, env.STOP_KEY)
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    want = hmac.new(
        OP_KEY, b"fleetsafe-operator-v1\x00fleetsafe/stops/stop\x00" + canonical, hashlib.sha256
    ).hexdigest()
    assert json.loads(payload)["mac"] == want


def test_a_sealed_payload_is_compact_sorted_json_with_its_mac() -> None:
    """The payload itself is canonical (it is what a latched stop is served back as, and what
    the size limit counts), not just the bytes the MAC covers."""
    payload = env.seal(stop_fields(), OP_KEY, env.STOP_KEY)
    obj = json.loads(payload)
    assert payload == json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()
    assert b" " not in payload.replace(b"person on the floor", b"")


def test_bodies_carry_exactly_the_documented_members() -> None:
    stop = Stop("s9", Scope(DRONE, "d1"), LAND, "battery fire", "alice", NOW)
    assert env.stop_body(stop, 7) == {
        "type": "stop", "stop_id": "s9", "scope": {"kind": "drone", "target": "d1"},
        "action": "land", "reason": "battery fire", "operator_id": "alice", "seq": 7,
        "stamp_ns": NOW,
    }  # fmt: skip
    zone = Scope(ZONE, "bay", POLY, (0.0, 2.5))
    release = env.release_body(Release(zone, "clear", "alice", NOW), 3)
    # a release names its zone; it carries no geometry
    assert release["scope"] == {"kind": "zone", "target": "bay"}
    assert env.scope_json(Scope(DRONE, "d1")) == {"kind": "drone", "target": "d1"}
    assert env.scope_json(Scope(FLEET)) == {"kind": "fleet"}


def test_a_message_signed_with_any_of_the_principals_keys_opens() -> None:
    """Key rotation: the current key and the previous one both verify, whichever is listed
    last."""
    v = verifier()
    for key in (OP_KEY, OLD_KEY):
        assert isinstance(v.open_stop(env.seal(stop_fields(), key, env.STOP_KEY), NOW), Stop)
    refused = v.open_stop(env.seal(stop_fields(), PANEL_KEY, env.STOP_KEY), NOW)
    assert refused == env.Refused(env.BAD_MAC, "", "alice")


# --- refusals: reason, detail and principal -------------------------------------------------


def test_refusals_before_the_mac_is_checked_say_what_was_wrong() -> None:
    v = verifier()
    assert v.open_stop(b"not json", NOW) == env.Refused(env.MALFORMED, "not JSON: JSONDecodeError")
    assert v.open_stop(b'{"operator_id": 3}', NOW) == env.Refused(
        env.MALFORMED, "member operator_id"
    )
    assert v.open_stop(raw({"operator_id": "mallory"}), NOW) == env.Refused(
        env.UNKNOWN_OPERATOR, "mallory", "mallory"
    )
    no_mac = {k: v for k, v in json.loads(env.seal(stop_fields(), OP_KEY, env.STOP_KEY)).items()}
    del no_mac["mac"]
    assert v.open_stop(raw(no_mac), NOW) == env.Refused(env.MISSING_MAC, "", "alice")
    for mac in (5, "ab" * 31, ["0" * 64]):
        assert v.open_stop(raw({**no_mac, "mac": mac}), NOW) == env.Refused(
            env.BAD_MAC, "mac is not 64 hex digits", "alice"
        ), mac
    wrong = {**no_mac, "mac": "0" * 64}
    assert v.open_stop(raw(wrong), NOW) == env.Refused(env.BAD_MAC, "", "alice")


def test_a_member_that_has_no_canonical_form_is_malformed_not_a_crash() -> None:
    """NaN parses as JSON but has no canonical form, so no MAC can be computed over it."""
    payload = b'{"operator_id": "alice", "mac": "' + b"0" * 64 + b'", "reason": NaN}'
    assert verifier().open_stop(payload, NOW) == env.Refused(
        env.MALFORMED, "not canonical JSON: ValueError", "alice"
    )


def test_a_zone_polygon_of_hundreds_of_vertices_fits_the_operator_limit() -> None:
    """The operator envelope's limit (16 KiB) is its own, above the limited commands' 4 KiB."""
    poly = [[round(10 * math.cos(i / 50), 6), round(10 * math.sin(i / 50), 6)] for i in range(300)]
    body = stop_fields(scope={"kind": "zone", "target": "hall", "polygon": poly, "z_m": [0, 3]})
    payload = env.seal(body, OP_KEY, env.STOP_KEY)
    assert 4096 < len(payload) <= env.MAX_PAYLOAD_BYTES
    stop = verifier().open_stop(payload, NOW)
    assert isinstance(stop, Stop) and len(stop.scope.polygon) == 300


def test_a_message_of_one_kind_signed_for_the_key_of_another_is_malformed() -> None:
    release = env.release_body(Release(Scope(FLEET), "clear", "alice", NOW), 1)
    stop_on_release_key = env.seal(stop_fields(), OP_KEY, env.RELEASE_KEY)
    assert verifier().open_release(stop_on_release_key, NOW) == env.Refused(
        env.MALFORMED, "type 'stop' on the release key", "alice"
    )
    release_on_stop_key = env.seal(release, OP_KEY, env.STOP_KEY)
    assert verifier().open_stop(release_on_stop_key, NOW) == env.Refused(
        env.MALFORMED, "type 'release' on the stop key", "alice"
    )


def test_a_malformed_stop_is_attributed_to_its_operator() -> None:
    assert open_stop(stop_fields(action="pause")) == env.Refused(
        env.MALFORMED, "member action", "alice"
    )


def test_a_stop_reason_is_limited_to_512_characters() -> None:
    assert isinstance(open_stop(stop_fields(reason="r" * 512)), Stop)
    assert open_stop(stop_fields(reason="r" * 513)) == env.Refused(
        env.MALFORMED, "member reason", "alice"
    )
    assert open_stop(stop_fields(reason=5)) == env.Refused(env.MALFORMED, "member reason", "alice")


def test_scopes_that_do_not_parse_name_the_member() -> None:
    zone = {"kind": "zone", "target": "bay", "polygon": [[0, 0], [4, 0], [4, 4]], "z_m": [0, 2]}
    for scope, member in [
        ("fleet", "scope"),
        ({"kind": "drone"}, "scope.target"),
        ({"kind": "drone", "target": ""}, "scope.target"),
        ({"kind": "drone", "target": 5}, "scope.target"),
        ({**zone, "polygon": "square"}, "scope.polygon"),
        ({**zone, "polygon": [[0, 0], [4, 0, 1], [4, 4]]}, "scope.polygon"),
        ({**zone, "polygon": [[0, 0], [4, 0], [4, True]]}, "scope.polygon"),
        ({**zone, "z_m": [0, 1, 2]}, "scope.z_m"),
        ({**zone, "z_m": 2}, "scope.z_m"),
    ]:
        refused = open_stop(stop_fields(scope=scope))
        assert refused == env.Refused(env.MALFORMED, f"member {member}", "alice"), scope


def test_a_drone_stop_opens_on_its_drone() -> None:
    stop = open_stop(stop_fields(scope={"kind": "drone", "target": "d7"}))
    assert isinstance(stop, Stop)
    assert stop.scope.kind == DRONE and stop.scope.target == "d7"
    assert stop.scope.covers("d7", None) and not stop.scope.covers("d8", None)


def test_a_zone_height_band_may_be_open_at_either_end() -> None:
    """None (or no `z_m` at all) is an open end; a sealed unbounded zone comes back unbounded."""
    zone = {"kind": "zone", "target": "bay", "polygon": [[0, 0], [4, 0], [4, 4]]}
    for z_m, want in [
        ([None, 2.0], (-math.inf, 2.0)),
        ([0.5, None], (0.5, math.inf)),
        ([None, None], (-math.inf, math.inf)),
        (None, (-math.inf, math.inf)),
    ]:
        scope = dict(zone) if z_m is None else {**zone, "z_m": z_m}
        stop = open_stop(stop_fields(scope=scope))
        assert isinstance(stop, Stop) and stop.scope.z_m == want, z_m
    unbounded = Stop("s2", Scope(ZONE, "bay", POLY), HOLD, "", "alice", NOW)
    stop = verifier().open_stop(env.seal(env.stop_body(unbounded, 1), OP_KEY, env.STOP_KEY), NOW)
    assert isinstance(stop, Stop) and stop.scope.z_m == (-math.inf, math.inf)
    assert stop.scope.polygon == POLY


def test_a_release_names_a_zone_without_its_geometry() -> None:
    zone = Scope(ZONE, "bay", POLY, (0.0, 2.5))
    opened = open_release(env.release_body(Release(zone, "clear", "alice", NOW), 1))
    assert isinstance(opened, Release)
    assert opened.scope == Scope(ZONE, "bay") and opened.scope.polygon == ()
    assert opened.reason == "clear" and opened.operator_id == "alice" and opened.stamp_ns == NOW


def test_release_refusals_say_why_and_whose() -> None:
    v = verifier()
    panel = env.seal(
        env.release_body(Release(Scope(FLEET), "", "panel", NOW), 1), PANEL_KEY, env.RELEASE_KEY
    )
    assert v.open_release(panel, NOW) == env.Refused(
        env.UNAUTHORIZED, "panel may stop but not release", "panel"
    )
    bad = release_fields(scope={"kind": "drone"})
    assert open_release(bad) == env.Refused(env.MALFORMED, "member scope.target", "alice")
    assert open_release(release_fields(seq="1")) == env.Refused(
        env.MALFORMED, "member seq", "alice"
    )


# --- freshness and replay -------------------------------------------------------------------


def test_the_freshness_window_includes_its_edges() -> None:
    v = verifier()
    age, ahead = v.max_age_ns, v.max_future_ns
    assert isinstance(open_release(release_fields(stamp_ns=NOW - age)), Release)
    assert open_release(release_fields(stamp_ns=NOW - age - 1)) == env.Refused(
        env.STALE, f"stamp_ns {NOW - age - 1}", "alice"
    )
    assert isinstance(open_release(release_fields(stamp_ns=NOW + ahead)), Release)
    assert open_release(release_fields(stamp_ns=NOW + ahead + 1)) == env.Refused(
        env.FUTURE, f"stamp_ns {NOW + ahead + 1}", "alice"
    )


def test_the_replay_record_keeps_the_highest_seq_and_the_newest_stamp() -> None:
    v = verifier()

    def release(seq: int, stamp: int, wall: int) -> Release | env.Refused:
        body = release_fields(seq=seq, stamp_ns=stamp)
        return v.open_release(env.seal(body, OP_KEY, env.RELEASE_KEY), wall)

    assert isinstance(release(5, NOW, NOW), Release)
    assert isinstance(release(6, NOW + 1, NOW + 1), Release)
    assert isinstance(release(7, NOW + 2, NOW + 2), Release)  # each higher seq is accepted
    assert release(7, NOW + 2, NOW + 3) == env.Refused(env.REPLAYED, "seq 7", "alice")
    assert release(6, NOW + 3, NOW + 3) == env.Refused(env.REPLAYED, "seq 6", "alice")


def test_a_replay_is_refused_up_to_the_last_instant_it_is_fresh() -> None:
    v = verifier()
    payload = env.seal(release_fields(seq=5), OP_KEY, env.RELEASE_KEY)
    assert isinstance(v.open_release(payload, NOW), Release)
    assert v.open_release(payload, NOW + v.max_age_ns) == env.Refused(
        env.REPLAYED, "seq 5", "alice"
    )


def test_a_higher_seq_with_an_older_stamp_does_not_shorten_the_replay_window() -> None:
    """The record keeps the newest stamp seen, so a message stamped ahead stays protected
    against replay for as long as it is itself fresh."""
    v = verifier()
    ahead = env.seal(release_fields(seq=5, stamp_ns=NOW + 400 * MS), OP_KEY, env.RELEASE_KEY)
    older = env.seal(release_fields(seq=6, stamp_ns=NOW - 1500 * MS), OP_KEY, env.RELEASE_KEY)
    assert isinstance(v.open_release(ahead, NOW), Release)
    assert isinstance(v.open_release(older, NOW), Release)
    # 2.2 s later the older one is out of the window, the one stamped ahead is not
    assert v.open_release(ahead, NOW + 2200 * MS) == env.Refused(env.REPLAYED, "seq 5", "alice")


# --- heartbeats -----------------------------------------------------------------------------


def test_a_heartbeat_on_another_interlocks_key_is_refused_with_both_named() -> None:
    hb = env.Heartbeat("panel", Scope(FLEET), HOLD, 500 * MS, False, 1, NOW)
    other = env.heartbeat_key("alice")
    payload = env.seal(env.heartbeat_body(hb), PANEL_KEY, other)
    assert verifier().open_heartbeat(payload, other, NOW) == env.Refused(
        env.MALFORMED, "heartbeat of panel on fleetsafe/stops/heartbeat/alice", "panel"
    )


def test_a_heartbeat_timeout_is_a_number_of_milliseconds_in_0_to_60000() -> None:
    for ms in (0.5, 60_000.0):
        hb = open_heartbeat(heartbeat_fields(timeout_ms=ms))
        assert isinstance(hb, env.Heartbeat) and hb.timeout_ns == round(ms * MS), ms
    for ms, why in [(0, "member timeout_ms"), (0.0, "member timeout_ms"),
                    (60_000.5, "member timeout_ms"), (True, "member timeout_ms"),
                    ("500", "member timeout_ms")]:  # fmt: skip
        assert open_heartbeat(heartbeat_fields(timeout_ms=ms)) == env.Refused(
            env.MALFORMED, why, "panel"
        ), ms


def test_malformed_heartbeats_name_the_member_and_the_interlock() -> None:
    for over, member in [
        ({"tripped": "yes"}, "tripped"),
        ({"tripped": 1}, "tripped"),
        ({"action": "pause"}, "action"),
        ({"scope": {"kind": "zone"}}, "scope.target"),
        ({"seq": 1.0}, "seq"),
    ]:
        assert open_heartbeat(heartbeat_fields(**over)) == env.Refused(
            env.MALFORMED, f"member {member}", "panel"
        ), over
