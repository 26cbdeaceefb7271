"""The native fast path for the two per-drone inputs: a pose and a velocity command.

At 50 Hz commands and 10 Hz poses per drone these two payloads are most of what a fleet's
supervisor reads, and decoding them was the largest cost of its decision thread after the
transport itself: `json` plus the hand-written checks of `json_codec` take ~5.6 µs for a
command and ~9.4 µs for a pose. msgspec parses the same bytes into a typed schema, with the
same ranges, in C: ~0.4 and ~0.6 µs (`python -m supervisor.wire.json_native` prints both on
this machine). The saving is paid for in the served fraction and the latency of a fleet
at the decision thread's limit (docs/service.md, "Decoding inputs natively").

This is an accelerator only, never a second set of rules. `command` and `pose` return the
decoded fields when msgspec accepts the payload, and None otherwise; on None the caller takes
`json_codec`'s checked path, which decides and names every refusal. What msgspec accepts is
a subset of what the checked path accepts, with the same values (pinned by a differential
test, tests/service/test_json_native.py):
- the same ranges, inclusive (a number out of range, non-finite or of the wrong type, a list
  of the wrong length, a missing member, a negative stamp: refused here, named there);
- unknown members are skipped, duplicate members keep the last, as `json.loads` does;
- JSON's grammar only (no NaN or Infinity, no trailing data), as the checked path;
- only ASCII payloads of at most FAST_MAX_BYTES: the checked path decodes UTF-8 with its own
  rules, and nesting that deep cannot reach Python's recursion limit there.
The checks that need the arrival time or arithmetic (a stamp too far in the future, the
quaternion's norm) stay with the caller, applied to both paths alike.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from supervisor.wire import limits

FAST_MAX_BYTES = 1024  # a pose with 17-digit numbers is ~260 bytes

_Speed = Annotated[float, msgspec.Meta(ge=-limits.MAX_SPEED_MPS, le=limits.MAX_SPEED_MPS)]
_Position = Annotated[float, msgspec.Meta(ge=-limits.MAX_POSITION_M, le=limits.MAX_POSITION_M)]
_QuatComponent = Annotated[float, msgspec.Meta(ge=-2.0, le=2.0)]  # json_codec.quaternion's
_YawRate = Annotated[float, msgspec.Meta(ge=-limits.MAX_YAW_RATE_RPS, le=limits.MAX_YAW_RATE_RPS)]
_Stamp = Annotated[int, msgspec.Meta(ge=0)]


class _Command(msgspec.Struct):
    stamp_ns: _Stamp
    velocity_mps: tuple[_Speed, _Speed, _Speed]
    yaw_rate_rps: _YawRate | None = None


class _Pose(msgspec.Struct):
    stamp_ns: _Stamp
    position_m: tuple[_Position, _Position, _Position]
    orientation_wxyz: tuple[_QuatComponent, _QuatComponent, _QuatComponent, _QuatComponent]
    velocity_mps: tuple[_Speed, _Speed, _Speed]


_COMMAND = msgspec.json.Decoder(_Command)
_POSE = msgspec.json.Decoder(_Pose)
_REFUSED = (msgspec.ValidationError, msgspec.DecodeError)


def command(
    payload: bytes,
) -> tuple[int, tuple[float, float, float], float | None] | None:
    """(stamp_ns, velocity_mps, yaw_rate_rps or None), or None: take the checked path."""
    if len(payload) > FAST_MAX_BYTES or not payload.isascii():
        return None
    try:
        c = _COMMAND.decode(payload)
    except _REFUSED:
        return None
    return c.stamp_ns, c.velocity_mps, c.yaw_rate_rps


def pose(
    payload: bytes,
) -> (
    tuple[
        int,
        tuple[float, float, float],
        tuple[float, float, float, float],
        tuple[float, float, float],
    ]
    | None
):
    """(stamp_ns, position_m, orientation_wxyz, velocity_mps), or None: take the checked path."""
    if len(payload) > FAST_MAX_BYTES or not payload.isascii():
        return None
    try:
        p = _POSE.decode(payload)
    except _REFUSED:
        return None
    return p.stamp_ns, p.position_m, p.orientation_wxyz, p.velocity_mps


def _main() -> None:  # pragma: no cover - prints this machine's figures
    import json
    import timeit

    from supervisor.wire import json_codec

    cmd = json.dumps({"stamp_ns": 1_797_000_000_000_000_000, "velocity_mps": [0.5, -0.25, 0.1],
                      "yaw_rate_rps": 0.05}).encode()  # fmt: skip
    pos = json.dumps({"stamp_ns": 1_797_000_000_000_000_000, "position_m": [1.5, 2.5, 1.2],
                      "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
                      "velocity_mps": [0.5, -0.25, 0.1]}).encode()  # fmt: skip
    now = 1_797_000_000_000_000_000
    n = 100_000
    rows = [
        ("command, json_codec.decode_command", lambda: json_codec.decode_command(cmd, "d", now)),
        ("command, checked path only", lambda: json_codec.decode_command_checked(cmd, "d", now)),
        ("command, msgspec alone", lambda: command(cmd)),
        ("pose, json_codec.decode_pose", lambda: json_codec.decode_pose(pos, "d", now)),
        ("pose, checked path only", lambda: json_codec.decode_pose_checked(pos, "d", now)),
        ("pose, msgspec alone", lambda: pose(pos)),
    ]
    for name, fn in rows:
        best = min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6
        print(f"{name:40} {best:6.2f} µs")


if __name__ == "__main__":  # pragma: no cover
    _main()
