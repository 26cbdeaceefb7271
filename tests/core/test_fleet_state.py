"""`FleetState.apply_poses` / `apply_commands` (the simulator's array ingestion) leave the
state exactly as `apply_pose` / `apply_command` applied drone by drone."""

from __future__ import annotations

import numpy as np
import pytest

from supervisor.core.inputs import Pose, VelocityCommand
from supervisor.core.state import ROW_ARRAYS, FleetState


def _fleet(rng: np.random.Generator, n: int) -> FleetState:
    fleet = FleetState([f"d{i}" for i in range(n)], [0] * n)
    for i in range(n):  # some history: earlier inputs, and refusals that must clear or stay
        fleet.apply_pose(
            Pose(f"d{i}", 5, tuple(rng.normal(size=3)), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), 7
        )
        fleet.apply_command(VelocityCommand(f"d{i}", 6, tuple(rng.normal(size=3)), 0.5), 7)
        if rng.random() < 0.3:
            fleet.reject_pose(f"d{i}", "pose: position_m: not finite")
        if rng.random() < 0.3:
            fleet.reject_command(f"d{i}", "cmd_vel: velocity_mps: not finite")
    return fleet


def _same(a: FleetState, b: FleetState) -> None:
    for name in ROW_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    assert a.invalid_reason == b.invalid_reason


@pytest.mark.parametrize("seed", range(20))
def test_array_ingestion_equals_one_input_at_a_time(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    one = _fleet(rng, n)
    many = one.copy()
    rows = np.flatnonzero(rng.random(n) < 0.7)  # the drones that send (the rest are silent)
    pos, vel = rng.normal(size=(len(rows), 3)), rng.normal(size=(len(rows), 3))
    cmd = rng.normal(size=(n, 3)) * 4
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    stamp, recv = 1_000 + int(rng.integers(-5, 5)), 1_000  # a stamp ahead of arrival too
    for k, i in enumerate(rows.tolist()):
        one.apply_pose(Pose(f"d{i}", stamp, tuple(pos[k]), tuple(quat), tuple(vel[k])), recv)
    many.apply_poses(rows, pos, quat, vel, stamp, recv)
    _same(one, many)
    for i in range(n):
        one.apply_command(VelocityCommand(f"d{i}", stamp, tuple(cmd[i])), recv)
    many.apply_commands(np.arange(n), cmd, stamp, recv)
    _same(one, many)
