"""Fuzzed payloads for every input key of the wire contract (JSON and ROS 2 CDR), seeded.

Kinds: random bytes; nesting; truncated JSON; oversized payloads; valid messages with members
removed or replaced by NaN, infinities, huge or negative numbers, wrong types, long strings;
UTF-16 text; for CDR keys random bytes and plausible headers with non-finite doubles.
"""

from __future__ import annotations

import json
import random
import struct
import time

from supervisor.wire import keys

TARGET, ROS_TARGET = "d1", ("r1", "robots/r1")
FUZZ_KEYS = [
    keys.pose(TARGET),
    keys.cmd_vel(TARGET),
    keys.detections("cam-1"),
    keys.ros_odom(ROS_TARGET[1]),
    keys.ros_cmd_vel(ROS_TARGET[1]),
]


def valid(key: str, rng: random.Random) -> dict[str, object]:
    now = time.time_ns()
    if key.endswith("/pose"):
        return {
            "stamp_ns": now,
            "position_m": [0.0, 0.0, 1.0],
            "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
            "velocity_mps": [0.0, 0.0, 0.0],
        }
    if key.endswith("/cmd_vel"):
        return {"stamp_ns": now, "velocity_mps": [1.0, 0.0, 0.0], "yaw_rate_rps": 0.1}
    return {"stamp_ns": now, "persons": [{"id": "p", "position_m": [1.0, 2.0, 0.0]}]}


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
        body = struct.pack(
            "<6d", *(rng.choice([float("nan"), float("inf"), 1e300, 0.0]) for _ in range(6))
        )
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
    for _ in range(rng.randrange(1, 4)):
        field = rng.choice([*obj.keys(), "extra"])
        if kind == 4:
            obj.pop(field, None)
        else:
            obj[field] = rng.choice(NASTY)
    text = json.dumps(obj, allow_nan=True)
    return text.encode() if kind != 8 else text.encode("utf-16")
