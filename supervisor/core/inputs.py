"""The supervisor's inputs as plain, already-validated values.

Codecs (`supervisor.wire`) turn payloads into these; the recorder logs them; replay rebuilds
them from a log; the core's state ingests them. No I/O here. All vectors are world frame
(see docs/ARCHITECTURE.md), tuples of floats.
"""

from __future__ import annotations

from dataclasses import dataclass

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
