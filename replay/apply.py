"""What the service does with each logged input, applied to a rebuilt core in log order.

`apply_input` mirrors supervisor/service/sink.py and ingest.py: a pose or command of a drone in
the fleet updates its row; a detector frame replaces its source's view; a refusal marks the
input invalid until the next valid one, unless the key itself was refused. `BY_SCHEMA` gives
the same for each input schema's decoded values, for the replay loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from replay.decode import InputValue
from replay.logsession import Core
from supervisor.core.inputs import (
    Detections,
    Pose,
    Rejected,
    VelocityCommand,
    rejection_effect,
)
from supervisor.stops.record import StopRecord


def apply_input(core: Core, kind: str, recv_ns: int, value: InputValue) -> None:
    """Exactly what the service does with each input (see supervisor.service.sink)."""
    if kind == "pose" and isinstance(value, Pose):
        _apply_pose(core, recv_ns, value)
    elif kind == "cmd_vel" and isinstance(value, VelocityCommand):
        _apply_command(core, recv_ns, value)
    elif isinstance(value, Detections):
        _apply_detections(core, recv_ns, value)
    elif isinstance(value, Rejected):
        _reject(core, value)
    elif isinstance(value, StopRecord):
        value.apply_to(core.stops)


def _apply_pose(core: Core, recv_ns: int, value: Any) -> None:
    if value.drone_id in core.fleet.index:
        core.fleet.apply_pose(value, recv_ns)


def _apply_command(core: Core, recv_ns: int, value: Any) -> None:
    if value.drone_id in core.fleet.index:
        core.fleet.apply_command(value, recv_ns)


def _apply_detections(core: Core, recv_ns: int, value: Any) -> None:
    core.detections.apply(value, recv_ns)


def _apply_rejected(core: Core, recv_ns: int, value: Any) -> None:
    _reject(core, value)


def _apply_stop(core: Core, recv_ns: int, value: Any) -> None:
    value.apply_to(core.stops)


# apply_input for each input schema's values (their decoders give one kind and type each)
BY_SCHEMA: dict[str, Callable[[Core, int, Any], None]] = {
    "Pose": _apply_pose,
    "VelocityCommand": _apply_command,
    "Detections": _apply_detections,
    "Rejected": _apply_rejected,
    "StopEvent": _apply_stop,
}


def _reject(core: Core, r: Rejected) -> None:
    """The service's rule (`rejection_effect`): a payload refused for its content marks the
    input invalid until the next valid one; a refused key changes no state."""
    effect = rejection_effect(r)
    if effect is None:
        return
    kind, target, detail = effect
    if kind == "detections":
        core.detections.reject(target)
    elif target in core.fleet.index:
        if kind == "pose":
            core.fleet.reject_pose(target, detail)
        else:
            core.fleet.reject_command(target, detail)
