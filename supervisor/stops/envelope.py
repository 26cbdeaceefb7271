"""Signed stop, release and interlock-heartbeat messages, and who may send them.

Keys (JSON, application/json):
- `fleetsafe/stops/stop`: a stop;
- `fleetsafe/stops/release`: a release;
- `fleetsafe/stops/heartbeat/<interlock id>`: a facility interlock's heartbeat (`fleetsafe estop`);
- `fleetsafe/stops/latched/<holder>`: a queryable on every shim and supervisor that answers
  with the signed stops it holds latched (a restarted supervisor or shim, and `fleetsafe stops`,
  read the latch back from there; each stop is re-verified on receipt).

The envelope is the limited commands' (supervisor/shim/envelope.py): canonical JSON, a `mac`
member of HMAC-SHA256 over a domain tag, the key expression and the canonical body, with its
own domain `fleetsafe-operator-v1` so that no supervisor- or drone-key message can verify as an
operator's. Each principal (an operator, or an interlock) has its own key, named by the
message's `operator_id`; a principal's `release` right is separate from its right to stop.

Members. Stop: `type="stop", stop_id, scope, action, reason, operator_id, seq, stamp_ns`.
Release: `type="release", scope, reason, operator_id, seq, stamp_ns`. Heartbeat:
`type="heartbeat", operator_id (= the interlock id), scope, action, timeout_ms, tripped, seq,
stamp_ns`. `scope` is `{"kind": "fleet"}`, `{"kind": "drone", "target": id}` or
`{"kind": "zone", "target": id, "polygon": [[x, y], ...], "z_m": [lo, hi]}`.

Freshness. A stop is accepted at any age and from any clock (applying one is always safe, a
latched stop read back after a restart is old by nature, and an operator's clock ahead of the
receiver's must not cost a stop: the guard orders it at its arrival); a release and a
heartbeat must be fresh (within `max_age_ns` of the receiver's wall clock) and carry a `seq`
above the last one accepted from that principal, so a recorded release cannot be replayed.

Pure: no clock, no zenoh, standard library only.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from supervisor.shim.envelope import (
    MAC_FIELD,
    MAC_HEX_LENGTH,
    canonical_body,
    int_member,
    json_object,
)
from supervisor.stops.latch import ACTIONS, FLEET, ZONE, Release, Scope, Stop

DOMAIN = b"fleetsafe-operator-v1"
STOP_KEY = "fleetsafe/stops/stop"
RELEASE_KEY = "fleetsafe/stops/release"
HEARTBEAT_PREFIX = "fleetsafe/stops/heartbeat"
ALL_HEARTBEATS = f"{HEARTBEAT_PREFIX}/*"
LATCHED_PREFIX = "fleetsafe/stops/latched"
ALL_LATCHED = f"{LATCHED_PREFIX}/*"
MAX_PAYLOAD_BYTES = 16384  # a zone polygon of a few hundred vertices

MALFORMED = "malformed"
MISSING_MAC = "missing_mac"
BAD_MAC = "bad_mac"
UNKNOWN_OPERATOR = "unknown_operator"
UNAUTHORIZED = "unauthorized"  # a principal without the release right
REPLAYED = "replayed"
STALE = "stale"
FUTURE = "future"


def heartbeat_key(interlock_id: str) -> str:
    return f"{HEARTBEAT_PREFIX}/{interlock_id}"


def latched_key(holder: str) -> str:
    return f"{LATCHED_PREFIX}/{holder}"


@dataclass(frozen=True, slots=True)
class Principal:
    """An operator or an interlock: its id, its keys (current first), and its rights."""

    operator_id: str
    keys: tuple[bytes, ...]
    may_release: bool = True


@dataclass(frozen=True, slots=True)
class Heartbeat:
    interlock_id: str
    scope: Scope
    action: str
    timeout_ns: int
    tripped: bool
    seq: int
    stamp_ns: int


@dataclass(frozen=True, slots=True)
class Refused:
    reason: str
    detail: str = ""
    operator_id: str | None = None


def _mac(key: bytes, key_expr: str, body: Mapping[str, Any]) -> str:
    data = DOMAIN + b"\x00" + key_expr.encode() + b"\x00" + canonical_body(body)
    return hmac.new(key, data, hashlib.sha256).hexdigest()


def scope_json(scope: Scope, geometry: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": scope.kind}
    if scope.kind != FLEET:
        out["target"] = scope.target
    if scope.kind == ZONE and geometry:
        out["polygon"] = [[x, y] for x, y in scope.polygon]
        lo, hi = scope.z_m
        out["z_m"] = [lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None]
    return out


def seal(body: Mapping[str, Any], key: bytes, key_expr: str) -> bytes:
    """The payload of `body` sealed with `key` for `key_expr`."""
    fields = {k: v for k, v in body.items() if k != MAC_FIELD}
    fields[MAC_FIELD] = _mac(key, key_expr, fields)
    return json.dumps(fields, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def stop_body(stop: Stop, seq: int) -> dict[str, Any]:
    return {
        "type": "stop",
        "stop_id": stop.stop_id,
        "scope": scope_json(stop.scope),
        "action": stop.action,
        "reason": stop.reason,
        "operator_id": stop.operator_id,
        "seq": seq,
        "stamp_ns": stop.stamp_ns,
    }


def release_body(release: Release, seq: int) -> dict[str, Any]:
    return {
        "type": "release",
        "scope": scope_json(release.scope, geometry=False),
        "reason": release.reason,
        "operator_id": release.operator_id,
        "seq": seq,
        "stamp_ns": release.stamp_ns,
    }


def heartbeat_body(hb: Heartbeat) -> dict[str, Any]:
    return {
        "type": "heartbeat",
        "operator_id": hb.interlock_id,
        "scope": scope_json(hb.scope),
        "action": hb.action,
        "timeout_ms": hb.timeout_ns / 1e6,
        "tripped": hb.tripped,
        "seq": hb.seq,
        "stamp_ns": hb.stamp_ns,
    }


@dataclass(slots=True)
class Verifier:
    """Opens operator messages: MAC under the named principal's key, rights, freshness, replay."""

    principals: Mapping[str, Principal]
    max_age_ns: int = 2_000_000_000
    max_future_ns: int = 500_000_000
    _last_seq: dict[tuple[str, str], tuple[int, int]] = field(default_factory=dict)

    def open_stop(self, payload: bytes, wall_ns: int) -> Stop | Refused:
        obj = self._authenticate(payload, STOP_KEY, "stop")
        if isinstance(obj, Refused):
            return obj
        try:
            stamp = int_member(obj, "stamp_ns")
            return Stop(
                stop_id=_str(obj, "stop_id"),
                scope=parse_scope(obj["scope"]),
                action=_choice(obj, "action", ACTIONS),
                reason=_str(obj, "reason"),
                operator_id=obj["operator_id"],
                stamp_ns=stamp,
                payload=bytes(payload),
            )
        except (KeyError, TypeError, ValueError) as exc:
            return Refused(MALFORMED, _what(exc), obj["operator_id"])

    def open_release(self, payload: bytes, wall_ns: int) -> Release | Refused:
        obj = self._authenticate(payload, RELEASE_KEY, "release")
        if isinstance(obj, Refused):
            return obj
        op = obj["operator_id"]
        if not self.principals[op].may_release:
            return Refused(UNAUTHORIZED, f"{op} may stop but not release", op)
        try:
            scope = parse_scope(obj["scope"], geometry=False)
            release = Release(scope, _str(obj, "reason"), op, 0)
            stamp = self._fresh(obj, "release", wall_ns)
        except (KeyError, TypeError, ValueError) as exc:
            return Refused(MALFORMED, _what(exc), op)
        if isinstance(stamp, Refused):
            return stamp
        return Release(release.scope, release.reason, op, stamp)

    def open_heartbeat(self, payload: bytes, key_expr: str, wall_ns: int) -> Heartbeat | Refused:
        obj = self._authenticate(payload, key_expr, "heartbeat")
        if isinstance(obj, Refused):
            return obj
        op = obj["operator_id"]
        if key_expr != heartbeat_key(op):
            return Refused(MALFORMED, f"heartbeat of {op} on {key_expr}", op)
        try:
            timeout_ms = obj["timeout_ms"]
            if isinstance(timeout_ms, bool) or not isinstance(timeout_ms, int | float):
                raise TypeError("timeout_ms")
            if not 0.0 < timeout_ms <= 60_000.0:
                raise ValueError("timeout_ms")
            tripped = obj["tripped"]
            if not isinstance(tripped, bool):
                raise TypeError("tripped")
            scope = parse_scope(obj["scope"])
            action = _choice(obj, "action", ACTIONS)
            seq = int_member(obj, "seq")
            stamp = self._fresh(obj, "heartbeat", wall_ns)
        except (KeyError, TypeError, ValueError) as exc:
            return Refused(MALFORMED, _what(exc), op)
        if isinstance(stamp, Refused):
            return stamp
        return Heartbeat(op, scope, action, round(timeout_ms * 1e6), tripped, seq, stamp)

    def _authenticate(self, payload: bytes, key_expr: str, kind: str) -> dict[str, Any] | Refused:
        obj = json_object(payload, MAX_PAYLOAD_BYTES)
        if isinstance(obj, str):
            return Refused(MALFORMED, obj)
        op = obj.get("operator_id")
        if not isinstance(op, str):
            return Refused(MALFORMED, "member operator_id")
        principal = self.principals.get(op)
        if principal is None:
            return Refused(UNKNOWN_OPERATOR, op, op)
        mac = obj.get(MAC_FIELD)
        if mac is None:
            return Refused(MISSING_MAC, "", op)
        if not isinstance(mac, str) or len(mac) != MAC_HEX_LENGTH:
            return Refused(BAD_MAC, "mac is not 64 hex digits", op)
        try:
            expected = [_mac(k, key_expr, obj) for k in principal.keys]
        except (ValueError, RecursionError) as exc:
            return Refused(MALFORMED, f"not canonical JSON: {exc.__class__.__name__}", op)
        ok = False
        for candidate in expected:  # every key (rotation), no short-circuit
            ok |= hmac.compare_digest(candidate, mac.lower())
        if not ok:
            return Refused(BAD_MAC, "", op)
        if obj.get("type") != kind:
            return Refused(MALFORMED, f"type {obj.get('type')!r} on the {kind} key", op)
        return obj

    def _fresh(self, obj: Mapping[str, Any], kind: str, wall_ns: int) -> int | Refused:
        """The window and replay checks of releases and heartbeats; records the accepted seq."""
        op, seq, stamp = obj["operator_id"], int_member(obj, "seq"), int_member(obj, "stamp_ns")
        if stamp < wall_ns - self.max_age_ns:
            return Refused(STALE, f"stamp_ns {stamp}", op)
        if stamp > wall_ns + self.max_future_ns:
            return Refused(FUTURE, f"stamp_ns {stamp}", op)
        prev = self._last_seq.get((kind, op))
        if prev is not None and prev[1] >= wall_ns - self.max_age_ns and seq <= prev[0]:
            return Refused(REPLAYED, f"seq {seq}", op)
        if prev is None or prev[1] < wall_ns - self.max_age_ns:
            self._last_seq[(kind, op)] = (seq, stamp)
        else:
            self._last_seq[(kind, op)] = (max(prev[0], seq), max(prev[1], stamp))
        return stamp


def parse_scope(obj: Any, geometry: bool = True) -> Scope:
    """A scope from its JSON; `geometry`: a zone must carry its polygon (stops, heartbeats)."""
    if not isinstance(obj, dict):
        raise TypeError("scope")
    kind = obj.get("kind")
    if kind == FLEET:
        return Scope(FLEET)
    target = obj.get("target")
    if not isinstance(target, str) or not target:
        raise TypeError("scope.target")
    if kind != ZONE:
        return Scope(str(kind), target)
    if not geometry:
        return Scope(ZONE, target)
    poly = obj.get("polygon")
    if not isinstance(poly, list):
        raise TypeError("scope.polygon")
    points = tuple((_finite(p[0]), _finite(p[1])) for p in poly if _pair(p))
    if len(points) != len(poly):
        raise TypeError("scope.polygon")
    z = obj.get("z_m", [None, None])
    if not isinstance(z, list) or len(z) != 2:
        raise TypeError("scope.z_m")
    lo = -math.inf if z[0] is None else _finite(z[0])
    hi = math.inf if z[1] is None else _finite(z[1])
    return Scope(ZONE, target, points, (lo, hi))


def _pair(p: Any) -> bool:
    return isinstance(p, list) and len(p) == 2


def _finite(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise TypeError("scope.polygon")
    return float(v)


def _str(obj: Mapping[str, Any], name: str) -> str:
    v = obj[name]
    if not isinstance(v, str) or len(v) > 512:
        raise TypeError(name)
    return v


def _choice(obj: Mapping[str, Any], name: str, allowed: tuple[str, ...]) -> str:
    v = obj[name]
    if v not in allowed:
        raise ValueError(name)
    return str(v)


def _what(exc: Exception) -> str:
    return f"member {exc.args[0] if exc.args else '?'}"
