"""The envelope: canonical form, MAC binding to key expression, refusals by reason."""

from __future__ import annotations

import hashlib
import hmac
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.shim import envelope as env

KEY = bytes(range(32))


def fields(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "drone_id": "d1",
        "supervisor_id": "s1",
        "seq": 7,
        "stamp_ns": 1_700_000_000_000_000_000,
        "cmd_stamp_ns": 1_699_999_999_990_000_000,
        "velocity_mps": [1.0, -0.5, 0.25],
        "yaw_rate_rps": 0.1,
        "cap_mps": 1.5,
        "binding": "force",
        "reason": "person p3 at 2.10 m, body region head",
    }
    base.update(overrides)
    return base


def test_round_trip_and_canonical_form() -> None:
    payload = env.seal(fields(), KEY)
    obj = json.loads(payload)
    assert list(obj) == sorted(obj), "keys are sorted"
    assert b" " not in payload.replace(b"person p3 at 2.10 m, body region head", b"")
    # the MAC is reproducible from the documented definition alone
    body = {k: v for k, v in obj.items() if k != "mac"}
    canon = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    data = b"fleetsafe-envelope-v1\x00fleetsafe/drone/d1/cmd_vel_limited\x00" + canon.encode()
    assert obj["mac"] == hmac.new(KEY, data, hashlib.sha256).hexdigest()
    cmd = env.open_envelope(payload, KEY, "d1")
    assert isinstance(cmd, env.LimitedCommand)
    assert cmd.velocity_mps == (1.0, -0.5, 0.25)
    assert cmd.seq == 7 and cmd.cap_mps == 1.5 and cmd.supervisor_id == "s1"


def test_non_canonical_but_equal_json_still_verifies() -> None:
    payload = env.seal(fields(), KEY)
    pretty = json.dumps(json.loads(payload), indent=2).encode()
    assert isinstance(env.open_envelope(pretty, KEY, "d1"), env.LimitedCommand)


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda o: o.update(velocity_mps=[5.0, 0.0, 0.0]), env.BAD_MAC),
        (lambda o: o.update(cap_mps=9.0), env.BAD_MAC),
        (lambda o: o.update(seq=8), env.BAD_MAC),
        (lambda o: o.update(extra=1), env.BAD_MAC),
        (lambda o: o.pop("mac"), env.MISSING_MAC),
        (lambda o: o.update(mac="00" * 32), env.BAD_MAC),
        (lambda o: o.update(mac="zz"), env.BAD_MAC),
        (lambda o: o.update(mac=12), env.BAD_MAC),
    ],
)
def test_tampering_is_refused(mutate, reason) -> None:  # type: ignore[no-untyped-def]
    obj = json.loads(env.seal(fields(), KEY))
    mutate(obj)
    result = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
    assert isinstance(result, env.Refusal)
    assert result.reason == reason


def test_bound_to_drone_and_kind() -> None:
    for_d2 = env.seal(fields(drone_id="d2"), KEY)
    refused = env.open_envelope(for_d2, KEY, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.BAD_MAC
    # the same key, but a caps message can't pass as a limited command (domain separation)
    caps = env.seal_caps(fields(), KEY)
    refused = env.open_envelope(caps, KEY, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.BAD_MAC
    # without a key the drone id is still checked
    refused = env.open_envelope(env.seal(fields(drone_id="d2"), None), None, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.WRONG_DRONE


def test_other_key_and_rotation() -> None:
    other = b"\x01" * 32
    payload = env.seal(fields(), other)
    refused = env.open_envelope(payload, KEY, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.BAD_MAC
    assert isinstance(env.open_envelope(payload, [KEY, other], "d1"), env.LimitedCommand)


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xff\xfe",
        b"[]",
        b'{"drone_id": "d1"}',
        b'{"drone_id":"d1","supervisor_id":"s1","seq":1,"stamp_ns":1,"cmd_stamp_ns":1,'
        b'"velocity_mps":[NaN,0,0],"yaw_rate_rps":0,"cap_mps":1,"binding":"","reason":""}',
        b'{"drone_id":"d1","supervisor_id":"s1","seq":1.5,"stamp_ns":1,"cmd_stamp_ns":1,'
        b'"velocity_mps":[0,0,0],"yaw_rate_rps":0,"cap_mps":1,"binding":"","reason":""}',
        b'{"drone_id":"d1","supervisor_id":"s1","seq":1,"stamp_ns":1,"cmd_stamp_ns":1,'
        b'"velocity_mps":[0,0],"yaw_rate_rps":0,"cap_mps":1,"binding":"","reason":""}',
        b'{"drone_id":"d1","supervisor_id":"s1","seq":1,"stamp_ns":1,"cmd_stamp_ns":1,'
        b'"velocity_mps":[0,0,0],"yaw_rate_rps":0,"cap_mps":-1,"binding":"","reason":""}',
    ],
)
def test_malformed_without_key(payload: bytes) -> None:
    result = env.open_envelope(payload, None, "d1")
    assert isinstance(result, env.Refusal) and result.reason == env.MALFORMED


def test_nan_with_key_is_refused() -> None:
    obj = json.loads(env.seal(fields(), KEY))
    obj["yaw_rate_rps"] = float("nan")
    result = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
    assert isinstance(result, env.Refusal) and result.reason == env.MALFORMED


def test_seal_rejects_incomplete_and_non_finite() -> None:
    incomplete = fields()
    del incomplete["seq"]
    with pytest.raises(ValueError, match="seq"):
        env.seal(incomplete, KEY)
    with pytest.raises(ValueError):
        env.seal(fields(cap_mps=float("inf")), KEY)


def test_caps_round_trip() -> None:
    caps = {
        "drone_id": "d1",
        "supervisor_id": "s1",
        "seq": 3,
        "stamp_ns": 5,
        "cap_mps": 0.8,
        "binding": "separation",
        "reason": "r",
        "caps_mps": {"platform": 8.0, "zone": 3.0, "force": 1.2, "separation": 0.8},
        "nearest_person": None,
        "flags": [],
    }
    msg = env.open_caps(env.seal_caps(caps, KEY), KEY, "d1")
    assert isinstance(msg, env.CapsMessage) and msg.cap_mps == 0.8
    tampered = json.loads(env.seal_caps(caps, KEY))
    tampered["caps_mps"]["force"] = 9.0
    refused = env.open_caps(json.dumps(tampered).encode(), KEY, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.BAD_MAC


@settings(max_examples=300, deadline=None)
@given(position=st.integers(min_value=0), value=st.integers(min_value=0, max_value=255))
def test_any_byte_change_is_refused_or_means_the_same(position: int, value: int) -> None:
    payload = bytearray(env.seal(fields(), KEY))
    i = position % len(payload)
    payload[i] = value
    result = env.open_envelope(bytes(payload), KEY, "d1")
    if isinstance(result, env.LimitedCommand):  # e.g. a mac hex digit changed to upper case
        assert result == env.open_envelope(env.seal(fields(), KEY), KEY, "d1")


@pytest.mark.parametrize(
    "payload",
    [
        b"[" * 3000,
        b'{"mac":"' + b"0" * 64 + b'","x":' + b"[" * 990 + b"]" * 990 + b"}",
        b" " * (env.MAX_PAYLOAD_BYTES + 1),
        b'{"seq":' + b"9" * 5000 + b"}",
    ],
)
def test_hostile_payloads_are_refused_not_exceptions(payload: bytes) -> None:
    for key in (KEY, None):
        result = env.open_envelope(payload, key, "d1")
        # how deep json can nest depends on the stack left: malformed, or refused for its content
        assert isinstance(result, env.Refusal), result
        assert result.reason in (env.MALFORMED, env.WRONG_DRONE, env.BAD_MAC)


# Found by mutation testing (docs/mutation.md): edges the tests above did not pin.


def test_known_answer_mac_with_non_ascii_text() -> None:
    """The MAC of a fixed message, UTF-8 and unescaped in its canonical form: what a drone's own
    implementation of the documented definition must reproduce byte for byte."""
    payload = env.seal(fields(reason="personne à 2 m ✓"), KEY)
    assert "personne à 2 m ✓".encode() in payload  # not \\u-escaped
    assert json.loads(payload)["mac"] == (
        "6d89aaeaecdace185faf275c481a6a21965b2a5edcced5d09530b9a8b74e1d90"
    )


def test_sealing_a_limited_command_needs_its_own_members() -> None:
    incomplete = fields()
    del incomplete["velocity_mps"]
    with pytest.raises(ValueError, match="lacks velocity_mps"):
        env.seal(incomplete, KEY)


def test_a_zero_cap_is_a_valid_stop_and_a_negative_one_is_malformed() -> None:
    zero = env.open_caps(env.seal_caps(caps(cap_mps=0.0), KEY), KEY, "d1")
    assert isinstance(zero, env.CapsMessage) and zero.cap_mps == 0.0
    stop = env.open_envelope(env.seal(fields(cap_mps=0.0), KEY), KEY, "d1")
    assert isinstance(stop, env.LimitedCommand) and stop.cap_mps == 0.0
    bad = env.open_caps(env.seal_caps(caps(cap_mps=-0.1), KEY), KEY, "d1")
    assert isinstance(bad, env.Refusal) and bad.reason == env.MALFORMED
    assert bad.detail == "member cap_mps" and bad.supervisor_id == "s1"


def test_malformed_members_are_named_and_attributed() -> None:
    for velocity, member in (([True, 0.0, 0.0], "v"), ([1.0, 0.0], "velocity_mps")):
        r = env.open_envelope(env.seal(fields(velocity_mps=velocity), KEY), KEY, "d1")
        assert isinstance(r, env.Refusal) and r.reason == env.MALFORMED
        assert r.detail == f"member {member}" and r.supervisor_id == "s1"
    r = env.open_envelope(env.seal(fields(supervisor_id=5), KEY), KEY, "d1")
    assert isinstance(r, env.Refusal) and r.supervisor_id is None


def test_caps_text_members_are_optional_strings() -> None:
    c = caps()
    del c["binding"], c["reason"]
    bare = env.open_caps(env.seal_caps(c, KEY), KEY, "d1")
    assert isinstance(bare, env.CapsMessage) and (bare.binding, bare.reason) == ("", "")
    odd = env.open_caps(env.seal_caps(caps(binding=3, reason=None), KEY), KEY, "d1")
    assert isinstance(odd, env.CapsMessage) and (odd.binding, odd.reason) == ("3", "None")
    full = env.open_caps(env.seal_caps(caps(), KEY), KEY, "d1")
    assert isinstance(full, env.CapsMessage) and (full.binding, full.reason) == ("force", "test")
    assert full.supervisor_id == "s1"


def caps(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "drone_id": "d1",
        "supervisor_id": "s1",
        "seq": 1,
        "stamp_ns": 1_700_000_000_000_000_000,
        "cap_mps": 1.0,
        "binding": "force",
        "reason": "test",
    }
    base.update(overrides)
    return base


# Found by reading `_authenticate`'s mutation survivors (docs/mutation.md).


def test_every_key_of_a_rotation_is_tried_whatever_its_place() -> None:
    """`ok |= compare_digest(...)` → `ok = ...`: only the last key would count."""
    other = b"\x01" * 32
    for sealer in (KEY, other):
        payload = env.seal(fields(), sealer)
        for keys in ([KEY, other], [other, KEY]):
            assert isinstance(env.open_envelope(payload, keys, "d1"), env.LimitedCommand)
    assert isinstance(env.open_envelope(env.seal(fields(), KEY), [other, other], "d1"), env.Refusal)


def test_a_mac_in_upper_case_hex_is_the_same_mac() -> None:
    obj = json.loads(env.seal(fields(), KEY))
    obj["mac"] = obj["mac"].upper()
    assert obj["mac"] != obj["mac"].lower()
    opened = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
    assert opened == env.open_envelope(env.seal(fields(), KEY), KEY, "d1")


def test_a_payload_of_exactly_the_size_limit_is_read() -> None:
    payload = env.seal(fields(), KEY)
    padded = payload + b" " * (env.MAX_PAYLOAD_BYTES - len(payload))  # JSON allows trailing space
    assert len(padded) == env.MAX_PAYLOAD_BYTES
    assert isinstance(env.open_envelope(padded, KEY, "d1"), env.LimitedCommand)
    refused = env.open_envelope(padded + b" ", KEY, "d1")
    assert isinstance(refused, env.Refusal) and refused.reason == env.MALFORMED
    assert refused.detail == f"{env.MAX_PAYLOAD_BYTES + 1} bytes, over {env.MAX_PAYLOAD_BYTES}"


@pytest.mark.parametrize(
    ("mac", "reason", "detail"),
    [
        (None, env.MISSING_MAC, ""),
        ("ab" * 31, env.BAD_MAC, "mac is not 64 hex digits"),
        (int("1" * 64), env.BAD_MAC, "mac is not 64 hex digits"),
        ("0" * 64, env.BAD_MAC, ""),
    ],
)
def test_mac_refusals_are_told_apart_and_name_the_supervisor(
    mac: object, reason: str, detail: str
) -> None:
    obj = json.loads(env.seal(fields(), KEY))
    obj["mac"] = mac
    refused = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
    assert refused == env.Refusal(reason, detail, "s1")


def test_a_refusal_names_a_supervisor_id_only_when_it_is_a_string() -> None:
    for sid, named in (("s7", "s7"), (7, None), (None, None)):
        obj = json.loads(env.seal(fields(), KEY))
        obj["supervisor_id"] = sid  # the MAC no longer matches either
        refused = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
        assert isinstance(refused, env.Refusal) and refused.reason == env.BAD_MAC
        assert refused.supervisor_id == named, sid
    # without keys, another drone's command is refused by its drone_id (with keys its MAC,
    # bound to the drone, already fails), attributed to its supervisor
    wrong = env.open_envelope(env.seal(fields(drone_id="d2"), KEY), None, "d1")
    assert wrong == env.Refusal(env.WRONG_DRONE, "drone_id 'd2'", "s1")


# Found by mutation testing (fourth session, issue 19: mutmut run again on envelope.py): the
# opened messages' members that no test compared, the refusal details that name what was
# wrong, and who a refusal is attributed to.


def test_an_opened_command_and_caps_carry_every_member_as_sealed() -> None:
    cmd = env.open_envelope(env.seal(fields(), KEY), KEY, "d1")
    assert cmd == env.LimitedCommand(
        drone_id="d1", supervisor_id="s1", seq=7, stamp_ns=1_700_000_000_000_000_000,
        cmd_stamp_ns=1_699_999_999_990_000_000, velocity_mps=(1.0, -0.5, 0.25),
        yaw_rate_rps=0.1, cap_mps=1.5, binding="force",
        reason="person p3 at 2.10 m, body region head",
    )  # fmt: skip
    c = env.open_caps(env.seal_caps(caps(), KEY), KEY, "d1")
    assert isinstance(c, env.CapsMessage) and c.drone_id == "d1"
    assert (c.supervisor_id, c.binding, c.reason) == ("s1", "force", "test")
    odd = env.open_caps(env.seal_caps(caps(reason=7), KEY), KEY, "d1")
    assert isinstance(odd, env.CapsMessage) and odd.reason == "7"


@pytest.mark.parametrize(
    ("member", "value"),
    [("seq", "7"), ("stamp_ns", 1.5), ("binding", 5), ("reason", None), ("cap_mps", -0.1)],
)
def test_a_malformed_member_is_named_in_the_refusal(member: str, value: object) -> None:
    r = env.open_envelope(env.seal(fields(**{member: value}), KEY), KEY, "d1")
    assert isinstance(r, env.Refusal) and r.reason == env.MALFORMED
    assert (r.detail, r.supervisor_id) == (f"member {member}", "s1")


def test_a_caps_refusal_names_a_supervisor_id_only_when_it_is_a_string() -> None:
    r = env.open_caps(env.seal_caps(caps(supervisor_id=5), KEY), KEY, "d1")
    assert isinstance(r, env.Refusal) and r.reason == env.MALFORMED
    assert (r.detail, r.supervisor_id) == ("member supervisor_id", None)


def test_a_non_canonical_payload_is_refused_as_such_and_attributed() -> None:
    """NaN parses (Python's json reads it) but has no canonical form to check a MAC over."""
    obj = json.loads(env.seal(fields(), KEY))
    obj["yaw_rate_rps"] = float("nan")
    r = env.open_envelope(json.dumps(obj).encode(), KEY, "d1")
    assert isinstance(r, env.Refusal) and r.reason == env.MALFORMED
    assert (r.detail, r.supervisor_id) == ("not canonical JSON: ValueError", "s1")


def test_a_json_value_that_is_not_an_object_is_refused_saying_so() -> None:
    for payload in (b"[1, 2]", b"3", b'"text"'):
        r = env.open_envelope(payload, KEY, "d1")
        assert isinstance(r, env.Refusal) and r.reason == env.MALFORMED
        assert (r.detail, r.supervisor_id) == ("not a JSON object", None)
