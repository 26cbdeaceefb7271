"""JSON payloads (application/json): decoded and validated on arrival, encoded for output.

Validation is hand-written on top of `json.loads` (a pydantic model per message would cost more
than the decision itself). Poses and commands, the per-drone high-rate inputs, are first
offered to `json_native` (msgspec, in C, ~10× cheaper); whatever it does not accept takes the
checked path here, which alone decides and names refusals. Every refusal names the field
and what was wrong. Unknown members are ignored, so a client may add its own; missing,
ill-typed, non-finite, wrong-length and out-of-range members are refused, and so is a stamp too
far ahead of its arrival.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from typing import Any

from supervisor.core.inputs import (
    Detections,
    Person,
    Pose,
    Quat,
    Vec3,
    VelocityCommand,
    new_command,
    new_pose,
)
from supervisor.wire import json_native, limits
from supervisor.wire.errors import WireError


def _reject_constant(name: str) -> float:
    raise WireError("payload", f"non-finite number {name} is not JSON")


# One decoder for every payload: `json.loads(..., parse_constant=...)` builds a new one per call
# and sniffs the encoding, about 3 of its 4.5 µs for a command.
_DECODER = json.JSONDecoder(parse_constant=_reject_constant)
# The decoder's C scanner, called as `JSONDecoder.raw_decode` calls it, without the two Python
# frames of `decode` and `raw_decode` around it: ~1.5 µs of the ~4 a command's parse costs, paid
# on every input of every drone (docs/service.md, "Where the CPU goes").
_SCAN: Callable[[str, int], tuple[Any, int]] = _DECODER.scan_once  # type: ignore[attr-defined]
_TRAILING = re.compile(r"[ \t\n\r]*\Z")  # what json.decoder's WHITESPACE allows after it


def _loads(payload: bytes) -> Any:
    """`json.loads(payload, parse_constant=_reject_constant)`, same results and errors.

    A payload opening with `{` and a non-NUL byte is UTF-8 by `json.detect_encoding`'s rules
    (no BOM, not UTF-16/32), so it is decoded as such without sniffing, and scanned as
    `JSONDecoder.decode` scans it (nothing to skip before the `{`; only whitespace after the
    value); anything else takes `json.loads` itself."""
    if payload[:1] == b"{" and payload[1:2] != b"\x00":
        s = payload.decode("utf-8", "surrogatepass")
        try:
            obj, end = _SCAN(s, 0)
        except StopIteration as err:
            raise json.JSONDecodeError("Expecting value", s, err.value) from None
        if end != len(s) and _TRAILING.match(s, end) is None:
            trail = len(s) - len(s[end:].lstrip(" \t\n\r"))
            raise json.JSONDecodeError("Extra data", s, trail)
        return obj
    return json.loads(payload, parse_constant=_reject_constant)


def parse_object(payload: bytes) -> dict[str, Any]:
    if len(payload) > limits.MAX_PAYLOAD_BYTES:
        raise WireError("payload", f"{len(payload)} bytes exceeds {limits.MAX_PAYLOAD_BYTES}")
    try:
        obj = _loads(payload)
    except WireError:
        raise
    except (ValueError, UnicodeDecodeError) as exc:
        raise WireError("payload", f"not JSON ({exc})") from None
    except RecursionError:
        raise WireError("payload", "nested too deeply") from None
    if not isinstance(obj, dict):
        raise WireError("payload", f"expected a JSON object, got {type(obj).__name__}")
    return obj


def _number(obj: dict[str, Any], name: str, path: str, bound: float) -> float:
    v = obj[name]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise WireError(path, f"expected a number, got {type(v).__name__}")
    try:
        x = float(v)
    except OverflowError:
        raise WireError(path, f"integer of {len(str(v))} digits out of range") from None
    if not math.isfinite(x):
        raise WireError(path, "non-finite")
    if abs(x) > bound:
        raise WireError(path, f"{x:g} out of range ±{bound:g}")
    return x


_PLAIN_NUMBER = frozenset((float, int))  # not bool: type(True) is bool


def _vector(obj: dict[str, Any], name: str, path: str, n: int, bound: float) -> tuple[float, ...]:
    v = obj.get(name)
    # fast path, plain finite in-range numbers, in C calls (map) rather than generator frames:
    # ~1 µs less per vector, three vectors per pose
    if type(v) is list and len(v) == n and _PLAIN_NUMBER.issuperset(map(type, v)):
        try:
            f = tuple(map(float, v))
        except OverflowError:  # an integer beyond float: the checked path says which
            return _vector_checked(v, path, n, bound)
        if all(map(float(bound).__ge__, map(abs, f))):  # false for NaN and inf
            return f
    return _vector_checked(v, path, n, bound)


def _vector_checked(v: Any, path: str, n: int, bound: float) -> tuple[float, ...]:
    """The slow path: find the first bad element and say what is wrong with it."""
    if v is None:
        raise WireError(path, "missing")
    if not isinstance(v, list) or len(v) != n:
        got = f"length {len(v)}" if isinstance(v, list) else type(v).__name__
        raise WireError(path, f"expected a list of {n} numbers, got {got}")
    out = []
    for k, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise WireError(f"{path}[{k}]", f"expected a number, got {type(x).__name__}")
        try:
            f = float(x)
        except OverflowError:
            digits = len(str(x))
            raise WireError(f"{path}[{k}]", f"integer of {digits} digits out of range") from None
        if not math.isfinite(f):
            raise WireError(f"{path}[{k}]", "non-finite")
        if abs(f) > bound:
            raise WireError(f"{path}[{k}]", f"{f:g} out of range ±{bound:g}")
        out.append(f)
    return tuple(out)


def _vec3(obj: dict[str, Any], name: str, path: str, bound: float) -> Vec3:
    x, y, z = _vector(obj, name, path, 3, bound)
    return (x, y, z)


def stamp(obj: dict[str, Any], recv_ns: int, max_future_ns: int) -> int:
    v = obj.get("stamp_ns")
    if v is None:
        raise WireError("stamp_ns", "missing")
    if isinstance(v, bool) or not isinstance(v, int):
        raise WireError("stamp_ns", f"expected an integer (ns since the epoch), got {v!r:.40}")
    if v < 0:
        raise WireError("stamp_ns", f"{v} is negative")
    if v > recv_ns + max_future_ns:
        ahead_ns = v - recv_ns  # an integer of hundreds of digits is no float: say so
        ahead = f"{ahead_ns * 1e-9:.3f} s" if ahead_ns < 10**18 else "more than 1e9 s"
        raise WireError("stamp_ns", f"{ahead} in the future (clock not synchronized?)")
    return v


def _quat_norm(q: tuple[float, ...]) -> float:
    """The norm that both paths judge a quaternion by (within QUATERNION_NORM_TOLERANCE of 1)."""
    w, x, y, z = q
    return math.sqrt(w * w + x * x + y * y + z * z)


def quaternion(obj: dict[str, Any], name: str = "orientation_wxyz") -> Quat:
    w, x, y, z = _vector(obj, name, name, 4, 2.0)
    norm = _quat_norm((w, x, y, z))
    if abs(norm - 1.0) > limits.QUATERNION_NORM_TOLERANCE:
        raise WireError(name, f"norm {norm:.4f} is not 1 (expected a unit quaternion w, x, y, z)")
    return (w, x, y, z)


def decode_pose(
    payload: bytes, drone_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> Pose:
    """The native path when it accepts (json_native), else the checked path, which refuses."""
    fast = json_native.pose(payload)
    if fast is not None:
        stamp_ns, position_m, q, velocity_mps = fast
        if (
            stamp_ns <= recv_ns + max_future_ns
            and abs(_quat_norm(q) - 1.0) <= limits.QUATERNION_NORM_TOLERANCE
        ):
            return new_pose(drone_id, stamp_ns, position_m, q, velocity_mps)
    return decode_pose_checked(payload, drone_id, recv_ns, max_future_ns)


def decode_pose_checked(
    payload: bytes, drone_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> Pose:
    """`json.loads` and the hand-written checks: every refusal names its field."""
    obj = parse_object(payload)
    return Pose(
        drone_id=drone_id,
        stamp_ns=stamp(obj, recv_ns, max_future_ns),
        position_m=_vec3(obj, "position_m", "position_m", limits.MAX_POSITION_M),
        orientation_wxyz=quaternion(obj),
        velocity_mps=_vec3(obj, "velocity_mps", "velocity_mps", limits.MAX_SPEED_MPS),
    )


def decode_command(
    payload: bytes, drone_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> VelocityCommand:
    """The native path when it accepts (json_native), else the checked path, which refuses."""
    fast = json_native.command(payload)
    if fast is not None and fast[0] <= recv_ns + max_future_ns:
        stamp_ns, velocity_mps, yaw = fast
        return new_command(drone_id, stamp_ns, velocity_mps, 0.0 if yaw is None else yaw)
    return decode_command_checked(payload, drone_id, recv_ns, max_future_ns)


def decode_command_checked(
    payload: bytes, drone_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> VelocityCommand:
    """`json.loads` and the hand-written checks: every refusal names its field."""
    obj = parse_object(payload)
    yaw = 0.0
    if obj.get("yaw_rate_rps") is not None:
        yaw = _number(obj, "yaw_rate_rps", "yaw_rate_rps", limits.MAX_YAW_RATE_RPS)
    return VelocityCommand(
        drone_id=drone_id,
        stamp_ns=stamp(obj, recv_ns, max_future_ns),
        velocity_mps=_vec3(obj, "velocity_mps", "velocity_mps", limits.MAX_SPEED_MPS),
        yaw_rate_rps=yaw,
    )


def _person(p: Any, path: str) -> Person:
    if not isinstance(p, dict):
        raise WireError(path, f"expected an object, got {type(p).__name__}")
    pid = p.get("id")
    if isinstance(pid, int) and not isinstance(pid, bool):
        pid = str(pid)
    if not isinstance(pid, str) or not 0 < len(pid) <= limits.MAX_ID_LENGTH:
        raise WireError(f"{path}.id", f"expected a string of 1..{limits.MAX_ID_LENGTH} characters")
    velocity = None
    if p.get("velocity_mps") is not None:
        velocity = _vec3(p, "velocity_mps", f"{path}.velocity_mps", limits.MAX_SPEED_MPS)
    height = None
    if p.get("height_m") is not None:
        height = _number(p, "height_m", f"{path}.height_m", limits.MAX_PERSON_HEIGHT_M)
        if height <= 0.0:
            raise WireError(f"{path}.height_m", f"{height:g} must be positive")
    sigma = 0.0
    if p.get("position_sigma_m") is not None:
        sigma = _number(p, "position_sigma_m", f"{path}.position_sigma_m", 1e9)
        if not 0.0 <= sigma <= limits.MAX_POSITION_SIGMA_M:
            raise WireError(
                f"{path}.position_sigma_m", f"{sigma:g} outside [0, {limits.MAX_POSITION_SIGMA_M}]"
            )
    return Person(
        id=pid,
        position_m=_vec3(p, "position_m", f"{path}.position_m", limits.MAX_POSITION_M),
        velocity_mps=velocity,
        height_m=height,
        position_sigma_m=sigma,
    )


def decode_detections(
    payload: bytes, source_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> Detections:
    obj = parse_object(payload)
    persons = obj.get("persons")
    if not isinstance(persons, list):
        raise WireError("persons", "missing or not a list ([] is a heartbeat)")
    if len(persons) > limits.MAX_PERSONS_PER_FRAME:
        raise WireError("persons", f"{len(persons)} exceeds {limits.MAX_PERSONS_PER_FRAME}")
    return Detections(
        source_id=source_id,
        stamp_ns=stamp(obj, recv_ns, max_future_ns),
        persons=tuple(_person(p, f"persons[{k}]") for k, p in enumerate(persons)),
    )


def finite_or_none(x: float) -> float | None:
    """JSON has no infinity: an absent limit (inf) goes on the wire as null."""
    return x if math.isfinite(x) else None


def encode(fields: dict[str, Any]) -> bytes:
    return json.dumps(fields, separators=(",", ":"), allow_nan=False).encode()


def encode_pose(pose: Pose) -> bytes:
    return encode(
        {
            "stamp_ns": pose.stamp_ns,
            "position_m": list(pose.position_m),
            "orientation_wxyz": list(pose.orientation_wxyz),
            "velocity_mps": list(pose.velocity_mps),
        }
    )


def encode_command(cmd: VelocityCommand) -> bytes:
    return encode(
        {
            "stamp_ns": cmd.stamp_ns,
            "velocity_mps": list(cmd.velocity_mps),
            "yaw_rate_rps": cmd.yaw_rate_rps,
        }
    )


def encode_detections(frame: Detections) -> bytes:
    persons = []
    for p in frame.persons:
        d: dict[str, Any] = {"id": p.id, "position_m": list(p.position_m)}
        if p.velocity_mps is not None:
            d["velocity_mps"] = list(p.velocity_mps)
        if p.height_m is not None:
            d["height_m"] = p.height_m
        if p.position_sigma_m:
            d["position_sigma_m"] = p.position_sigma_m
        persons.append(d)
    return encode({"stamp_ns": frame.stamp_ns, "persons": persons})
