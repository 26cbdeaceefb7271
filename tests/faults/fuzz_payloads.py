"""Fuzzed payloads for every input key of the wire contract (JSON and ROS 2 CDR), seeded, and
as many valid ones for the same keys (the control).

Kinds: random bytes; nesting; truncated JSON; oversized payloads; valid messages with a required
member removed or replaced by NaN, infinities, huge or negative numbers, wrong types, long
strings; UTF-16 text; for CDR keys random bytes and plausible headers with non-finite doubles.
Every fuzzed payload is invalid by construction (a required member is always missing or wrong,
per the wire contract in docs/service.md), so a supervisor must refuse each one it decodes.
"""

from __future__ import annotations

import json
import random
import struct
import time

from supervisor.wire import cdr, keys, limits

TARGET, ROS_TARGET, SOURCE = "d1", ("r1", "robots/r1"), "cam-fuzz"
FUZZ_KEYS = [
    keys.pose(TARGET),
    keys.cmd_vel(TARGET),
    keys.detections(SOURCE),
    keys.ros_odom(ROS_TARGET[1]),
    keys.ros_cmd_vel(ROS_TARGET[1]),
]
# the members a valid message cannot do without (yaw_rate_rps is optional)
REQUIRED = {
    "pose": ("stamp_ns", "position_m", "orientation_wxyz", "velocity_mps"),
    "cmd_vel": ("stamp_ns", "velocity_mps"),
    "detections": ("stamp_ns", "persons"),
}


def valid(key: str, rng: random.Random, now: int | None = None) -> dict[str, object]:
    now = time.time_ns() if now is None else now
    if key.endswith("/pose"):
        return {
            "stamp_ns": now,
            "position_m": [0.0, 0.0, 1.0],
            "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
            "velocity_mps": [0.0, 0.0, 0.0],
        }
    if key.endswith("/cmd_vel"):
        return {"stamp_ns": now, "velocity_mps": [1.0, 0.0, 0.0], "yaw_rate_rps": 0.1}
    return {"stamp_ns": now, "persons": [{"id": "p", "position_m": [40.0, 40.0, 0.0]}]}


def valid_payload(key: str, stamp_ns: int, size: int = 0) -> bytes:
    """A valid message on `key` stamped `stamp_ns`, padded to about `size` bytes (members a
    reader ignores: a JSON "pad" string, trailing CDR bytes), never past the payload limit:
    the control round's payloads, as heavy on the wire as the fuzzed ones they stand for."""
    size = min(size, limits.MAX_PAYLOAD_BYTES - 1024)
    if key.startswith("robots/"):
        if key.endswith("/odom"):
            still = cdr.Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            odom = cdr.Odometry(
                stamp_ns, "map", "base", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0), still
            )
            body = cdr.encode_odometry(odom)
        else:
            body = cdr.encode_twist(cdr.Twist((0.5, 0.0, 0.0), (0.0, 0.0, 0.1)))
        return body + b"\x00" * max(0, size - len(body))
    obj = valid(key, random.Random(0), stamp_ns)
    base = len(json.dumps(obj))
    if size > base + 12:
        obj["pad"] = "A" * (size - base - 12)
    return json.dumps(obj).encode()


def _kind(key: str) -> str:
    return (
        "pose" if key.endswith("/pose") else "cmd_vel" if key.endswith("/cmd_vel") else "detections"
    )


NASTY: list[object] = [
    float("nan"),
    float("inf"),
    -1e308,
    1e308,
    -1,
    2**64,
    "1.0",
    None,
    True,
    [],
    {},
    [1.0] * 7,
    "x" * 5000,
    [[[[[]]]]],
    -(2**63),
    0.0,
]


def fuzz(key: str, rng: random.Random, deep: bool = False) -> bytes:
    kind = rng.randrange(9)
    if deep and not key.startswith("robots/"):  # nesting past Python's recursion limit
        return b"[" * rng.choice([2_000, 100_000]) + b"]" * rng.randrange(3)
    if key.startswith("robots/"):  # CDR: random bytes, or a plausible header with odd doubles
        if kind < 5:
            return rng.randbytes(rng.randrange(0, 400))
        doubles = [rng.choice([float("nan"), float("inf"), 1e300, 0.0]) for _ in range(6)]
        doubles[rng.randrange(3)] = rng.choice([float("nan"), float("inf")])  # never all finite
        body = struct.pack("<6d", *doubles)
        return b"\x00\x01\x00\x00" + body[: rng.randrange(len(body) + 1)]
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 600))
    if kind == 1:
        return b"[" * rng.choice([10, 900, 2_000, 100_000]) + b"]" * rng.randrange(3)  # nesting
    if kind == 2:
        return json.dumps(valid(key, rng)).encode()[: rng.randrange(1, 60)]  # truncated
    if kind == 3:
        big = rng.random() < 0.005  # a few over the 256 KiB payload limit
        return b'{"stamp_ns": 1, "pad": "' + b"A" * (300_000 if big else 1000) + b'"}'
    obj = valid(key, rng)
    required = REQUIRED[_kind(key)]
    for n in range(rng.randrange(1, 4)):
        # the first change always breaks a required member; later ones may touch any
        field = rng.choice(required) if n == 0 else rng.choice([*obj.keys(), "extra"])
        if kind == 4:
            obj.pop(field, None)
        else:
            bad = [v for v in NASTY if not (field == "persons" and v == [])]  # [] is a heartbeat
            obj[field] = rng.choice(bad)
    text = json.dumps(obj, allow_nan=True)
    return text.encode() if kind != 8 else text.encode("utf-16")
