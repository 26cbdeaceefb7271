"""The authenticated envelope of the supervisor's per-drone output messages.

Two messages are sealed: the limited command on `fleetsafe/drone/<id>/cmd_vel_limited` and the
caps on `fleetsafe/drone/<id>/caps`. Both are JSON objects (application/json). When a key is
configured they carry one more member, `mac`: lowercase hex of HMAC-SHA256 over

    MAC input = b"fleetsafe-envelope-v1" 0x00 <key expression, UTF-8> 0x00 <canonical body>

where the key expression is the exact one the message is published on (for example
`fleetsafe/drone/d7/cmd_vel_limited`), so a message sealed for drone A, or a caps message, can
never verify as drone B's limited command even if both keys were equal. The canonical body is the
UTF-8 encoding of `json.dumps(fields_without_mac, sort_keys=True, separators=(",", ":"),
ensure_ascii=False, allow_nan=False)`: keys sorted, no whitespace, integers as integers, floats
in Python's shortest round-trip form. The verifier parses the payload, removes `mac`,
re-serializes canonically and compares in constant time; any signer that does not reproduce the
canonical form exactly fails closed (refused, never applied).

Required members. Limited command: `drone_id, supervisor_id, seq, stamp_ns, cmd_stamp_ns,
velocity_mps [x, y, z], yaw_rate_rps, cap_mps, binding, reason`. Caps, when they are to be
trusted by the shim: `drone_id, supervisor_id, seq, stamp_ns, cap_mps` (the other caps members of
the wire contract may be present and are covered by the MAC too). `seq` is a strictly increasing
integer per supervisor and per message kind; `stamp_ns` is the supervisor's wall clock (Unix ns).
Sequence and freshness are checked by the stateful watchdog, not here.

Why HMAC-SHA256 with a per-drone symmetric key rather than Ed25519:
- nothing to install on the drone: `hmac`/`hashlib` are in the standard library, whereas Ed25519
  would need `cryptography` (or PyNaCl) and its native wheels on every companion computer;
- each drone holds only its own key, so a compromised drone can forge commands only for itself,
  which it controls anyway: the blast radius is one airframe. Every supervisor that serves a drone
  holds that drone's key; the supervisor host is trusted by construction (it decides the caps);
- verification is cheap: on this project's 2-core development machine the HMAC itself takes
  about 1.6 µs and the whole `open_envelope` (JSON parse, canonical re-serialization, HMAC) about
  18 µs, under 0.1 % of a core at 50 Hz; an Ed25519 verification alone costs tens of microseconds
  on such a core, more on a small ARM board, plus the native library.
The cost is that a key-holder can sign (no non-repudiation); the compliance logs on the
supervisor side, not signatures, are the audit trail.

This module is pure: no clock, no zenoh, standard library only.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

DOMAIN = b"fleetsafe-envelope-v1"
KIND_LIMITED = "cmd_vel_limited"
KIND_CAPS = "caps"
MAC_FIELD = "mac"
MAC_HEX_LENGTH = 64
MAX_PAYLOAD_BYTES = 4096  # a limited command is about 300 bytes; caps under 1 KiB

LIMITED_FIELDS = (
    "drone_id",
    "supervisor_id",
    "seq",
    "stamp_ns",
    "cmd_stamp_ns",
    "velocity_mps",
    "yaw_rate_rps",
    "cap_mps",
    "binding",
    "reason",
)
CAPS_FIELDS = ("drone_id", "supervisor_id", "seq", "stamp_ns", "cap_mps")

# Refusal reasons. Envelope-level ones are decided here; the watchdog adds the stateful ones.
MALFORMED = "malformed"  # not JSON, not an object, too large, missing/ill-typed member, non-finite
MISSING_MAC = "missing_mac"  # a key is configured but the message carries no mac
BAD_MAC = "bad_mac"  # forged, tampered, signed with another key or for another key expression
WRONG_DRONE = "wrong_drone"  # drone_id is not this drone
REPLAYED = "replayed"  # seq not greater than the last accepted from that supervisor
STALE = "stale"  # stamp older than the acceptance window on the drone's clock
FUTURE = "future"  # stamp further ahead than the window allows
REFUSAL_REASONS = (MALFORMED, MISSING_MAC, BAD_MAC, WRONG_DRONE, REPLAYED, STALE, FUTURE)

Keys = bytes | Sequence[bytes] | None


def key_expression(drone_id: str, kind: str = KIND_LIMITED) -> str:
    """The key expression a message of `kind` for `drone_id` is published on (and sealed for)."""
    if kind not in (KIND_LIMITED, KIND_CAPS):
        raise ValueError(f"unknown envelope kind {kind!r}")
    return f"fleetsafe/drone/{drone_id}/{kind}"


def _dumps(obj: Mapping[str, Any]) -> bytes:
    text = json.dumps(
        dict(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )
    return text.encode("utf-8")


def canonical_body(fields: Mapping[str, Any]) -> bytes:
    """Canonical UTF-8 JSON of every member except `mac` (sorted keys, no whitespace)."""
    return _dumps({k: v for k, v in fields.items() if k != MAC_FIELD})


def mac_input(fields: Mapping[str, Any], drone_id: str, kind: str = KIND_LIMITED) -> bytes:
    """The exact bytes HMAC-SHA256 is computed over."""
    return (
        DOMAIN
        + b"\x00"
        + key_expression(drone_id, kind).encode("utf-8")
        + b"\x00"
        + canonical_body(fields)
    )


def compute_mac(
    fields: Mapping[str, Any], key: bytes, drone_id: str, kind: str = KIND_LIMITED
) -> str:
    return hmac.new(key, mac_input(fields, drone_id, kind), hashlib.sha256).hexdigest()


def seal(fields: Mapping[str, Any], key: bytes | None, kind: str = KIND_LIMITED) -> bytes:
    """Serialize `fields` canonically, adding `mac` when `key` is given. Returns the payload.

    `fields["drone_id"]` names the drone (and so the key expression) the message is sealed for.
    Raises ValueError on a missing required member or a non-finite number.
    """
    required = LIMITED_FIELDS if kind == KIND_LIMITED else CAPS_FIELDS
    missing = [name for name in required if name not in fields]
    if missing:
        raise ValueError(f"{kind} message lacks {', '.join(missing)}")
    body = {k: v for k, v in fields.items() if k != MAC_FIELD}
    if key is not None:
        body[MAC_FIELD] = compute_mac(body, key, str(fields["drone_id"]), kind)
    return _dumps(body)


def seal_caps(fields: Mapping[str, Any], key: bytes | None) -> bytes:
    """`seal` for the caps message."""
    return seal(fields, key, KIND_CAPS)


@dataclass(frozen=True, slots=True)
class Refusal:
    reason: str  # one of REFUSAL_REASONS
    detail: str = ""
    supervisor_id: str | None = None


@dataclass(frozen=True, slots=True)
class LimitedCommand:
    drone_id: str
    supervisor_id: str
    seq: int
    stamp_ns: int
    cmd_stamp_ns: int
    velocity_mps: tuple[float, float, float]
    yaw_rate_rps: float
    cap_mps: float
    binding: str
    reason: str


@dataclass(frozen=True, slots=True)
class CapsMessage:
    drone_id: str
    supervisor_id: str
    seq: int
    stamp_ns: int
    cap_mps: float
    binding: str
    reason: str


def _key_list(key: Keys) -> list[bytes] | None:
    if key is None:
        return None
    if isinstance(key, bytes | bytearray):
        return [bytes(key)]
    return [bytes(k) for k in key]


def json_object(payload: bytes, max_bytes: int = MAX_PAYLOAD_BYTES) -> dict[str, Any] | str:
    """The payload as a JSON object, or why it is not one (a MALFORMED refusal's detail).
    Shared by every signed envelope (limited commands, caps, operator stops)."""
    if len(payload) > max_bytes:
        return f"{len(payload)} bytes, over {max_bytes}"
    try:
        obj = json.loads(payload)
    except (ValueError, RecursionError) as exc:
        return f"not JSON: {exc.__class__.__name__}"
    if not isinstance(obj, dict):
        return "not a JSON object"
    return obj


def _authenticate(payload: bytes, keys: Keys, drone_id: str, kind: str) -> dict[str, Any] | Refusal:
    obj = json_object(payload)
    if isinstance(obj, str):
        return Refusal(MALFORMED, obj)
    sid = obj.get("supervisor_id")
    sid = sid if isinstance(sid, str) else None
    key_list = _key_list(keys)
    if key_list is not None:
        mac = obj.get(MAC_FIELD)
        if mac is None:
            return Refusal(MISSING_MAC, "", sid)
        if not isinstance(mac, str) or len(mac) != MAC_HEX_LENGTH:
            return Refusal(BAD_MAC, "mac is not 64 hex digits", sid)
        try:
            data = mac_input(obj, drone_id, kind)
        except (ValueError, RecursionError) as exc:
            return Refusal(MALFORMED, f"not canonical JSON: {exc.__class__.__name__}", sid)
        expected = [hmac.new(k, data, hashlib.sha256).hexdigest() for k in key_list]
        # compare against every key (rotation) without short-circuiting on the first match
        ok = False
        for candidate in expected:
            ok |= hmac.compare_digest(candidate, mac.lower())
        if not ok:
            return Refusal(BAD_MAC, "", sid)
    if obj.get("drone_id") != drone_id:
        return Refusal(WRONG_DRONE, f"drone_id {obj.get('drone_id')!r}", sid)
    return obj


def int_member(obj: Mapping[str, Any], name: str) -> int:
    """`obj[name]` as an int (not a bool); TypeError naming it otherwise."""
    value = obj[name]
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(name)
    return value


def _float(obj: Mapping[str, Any], name: str) -> float:
    value = obj[name]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TypeError(name)
    return float(value)


def _str(obj: Mapping[str, Any], name: str) -> str:
    value = obj[name]
    if not isinstance(value, str):
        raise TypeError(name)
    return value


def open_envelope(payload: bytes, key: Keys, drone_id: str) -> LimitedCommand | Refusal:
    """Authenticate and validate a limited command for `drone_id`.

    `key` is this drone's key, a sequence of accepted keys (during a rotation), or None to accept
    unsealed messages (authentication off: for tests and benches only).
    """
    obj = _authenticate(payload, key, drone_id, KIND_LIMITED)
    if isinstance(obj, Refusal):
        return obj
    sid = obj.get("supervisor_id") if isinstance(obj.get("supervisor_id"), str) else None
    try:
        velocity = obj["velocity_mps"]
        if not isinstance(velocity, list) or len(velocity) != 3:
            raise TypeError("velocity_mps")
        vel = tuple(_float({"v": v}, "v") for v in velocity)
        cap = _float(obj, "cap_mps")
        if cap < 0.0:
            raise TypeError("cap_mps")
        return LimitedCommand(
            drone_id=drone_id,
            supervisor_id=_str(obj, "supervisor_id"),
            seq=int_member(obj, "seq"),
            stamp_ns=int_member(obj, "stamp_ns"),
            cmd_stamp_ns=int_member(obj, "cmd_stamp_ns"),
            velocity_mps=(vel[0], vel[1], vel[2]),
            yaw_rate_rps=_float(obj, "yaw_rate_rps"),
            cap_mps=cap,
            binding=_str(obj, "binding"),
            reason=_str(obj, "reason"),
        )
    except (KeyError, TypeError) as exc:
        return Refusal(MALFORMED, f"member {exc.args[0] if exc.args else '?'}", sid)


def open_caps(payload: bytes, key: Keys, drone_id: str) -> CapsMessage | Refusal:
    """Authenticate and validate a caps message for `drone_id` (see `open_envelope`)."""
    obj = _authenticate(payload, key, drone_id, KIND_CAPS)
    if isinstance(obj, Refusal):
        return obj
    sid = obj.get("supervisor_id") if isinstance(obj.get("supervisor_id"), str) else None
    try:
        cap = _float(obj, "cap_mps")
        if cap < 0.0:
            raise TypeError("cap_mps")
        binding = obj.get("binding", "")
        reason = obj.get("reason", "")
        return CapsMessage(
            drone_id=drone_id,
            supervisor_id=_str(obj, "supervisor_id"),
            seq=int_member(obj, "seq"),
            stamp_ns=int_member(obj, "stamp_ns"),
            cap_mps=cap,
            binding=binding if isinstance(binding, str) else str(binding),
            reason=reason if isinstance(reason, str) else str(reason),
        )
    except (KeyError, TypeError) as exc:
        return Refusal(MALFORMED, f"member {exc.args[0] if exc.args else '?'}", sid)
