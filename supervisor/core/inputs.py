"""The supervisor's inputs as plain, already-validated values.

Codecs (`supervisor.wire`) turn payloads into these; the recorder logs them; replay rebuilds
them from a log; the core's state ingests them. No I/O here. All vectors are world frame
(see docs/ARCHITECTURE.md), tuples of floats.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)


@dataclass(frozen=True, slots=True)
class Pose:
    drone_id: str
    stamp_ns: int
    position_m: Vec3
    orientation_wxyz: Quat
    velocity_mps: Vec3


@dataclass(frozen=True, slots=True)
class VelocityCommand:
    drone_id: str
    stamp_ns: int
    velocity_mps: Vec3
    yaw_rate_rps: float = 0.0


def slot_setters(cls: type) -> tuple[Callable[[Any, Any], None], ...]:
    """The setters of a slotted dataclass's fields, in field order: `object.__new__(cls)` and
    one call each build the value that `cls(...)` builds, without the `object.__setattr__`
    per field that a frozen dataclass's `__init__` pays (none of these classes validates)."""
    return tuple(getattr(cls, f.name).__set__ for f in fields(cls))


_NEW = object.__new__
_P0, _P1, _P2, _P3, _P4 = slot_setters(Pose)
_C0, _C1, _C2, _C3 = slot_setters(VelocityCommand)


def new_pose(
    drone_id: str, stamp_ns: int, position_m: Vec3, orientation_wxyz: Quat, velocity_mps: Vec3
) -> Pose:
    """`Pose(...)` by its slots: 0.88 -> 0.48 µs (timeit, best of 7), for the service's
    decoding of every pose (`json_codec.decode_pose`)."""
    pose = _NEW(Pose)
    _P0(pose, drone_id)
    _P1(pose, stamp_ns)
    _P2(pose, position_m)
    _P3(pose, orientation_wxyz)
    _P4(pose, velocity_mps)
    return pose


def new_command(
    drone_id: str, stamp_ns: int, velocity_mps: Vec3, yaw_rate_rps: float
) -> VelocityCommand:
    """`VelocityCommand(...)` by its slots: 0.72 -> 0.42 µs (timeit, best of 7), for the
    service's decoding of every command (`json_codec.decode_command`): at 500 drones, ~25,000
    a second on the decision thread."""
    cmd = _NEW(VelocityCommand)
    _C0(cmd, drone_id)
    _C1(cmd, stamp_ns)
    _C2(cmd, velocity_mps)
    _C3(cmd, yaw_rate_rps)
    return cmd


@dataclass(frozen=True, slots=True)
class Person:
    id: str
    position_m: Vec3
    velocity_mps: Vec3 | None = None
    height_m: float | None = None
    position_sigma_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Detections:
    """One detector frame. An empty `persons` is a heartbeat: "looked, saw nobody"."""

    source_id: str
    stamp_ns: int
    persons: tuple[Person, ...]


@dataclass(frozen=True, slots=True)
class Rejected:
    """A payload that failed validation, kept so the audit can see what was refused and why."""

    key: str  # the zenoh key it arrived on
    drone_id: str | None  # the drone it concerned, when the key names one
    source_id: str | None
    reason: str  # names the field and what was wrong


def rejection_effect(r: Rejected) -> tuple[str, str, str] | None:
    """What a refusal does to the state, as the service applies it (supervisor/service/ingest.py):
    (kind, drone or source id, detail) with kind `pose`, `cmd_vel` or `detections`, or None for
    a refused key (unknown drone, wrong codec, bad source id), which changes no state. Reasons
    read "<kind>: <field>: <problem>"; one without a kind prefix is placed by its key."""
    kind, _, detail = r.reason.partition(": ")
    if kind not in ("pose", "cmd_vel", "detections"):
        kind = (
            "pose"
            if r.key.endswith("/pose")
            else "detections"
            if "/detections/" in r.key
            else "cmd_vel"
        )
        detail = r.reason
    if detail.startswith("key: "):
        return None
    target = r.source_id if kind == "detections" else r.drone_id
    return None if target is None else (kind, target, detail)
