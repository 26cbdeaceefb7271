"""Found by mutation testing (docs/mutation.md, issue 19 item 7): the vectorized core
(core/engine.py) where the fast path does not go, so test_scalar_equivalence.py cannot pin it:
non-finite and degenerate inputs, which the fast path leaves to the vectorized core.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisor.core.reasons import Binding
from tests.core.fleet_builders import Scene, model


def _two_drones() -> Scene:
    s = Scene(model(), 2)
    s.pose(0, (0.0, 0.0, 1.2))
    s.pose(1, (40.0, 0.0, 1.2))
    s.command(0, (8.0, 0.0, 0.0))
    s.command(1, (8.0, 0.0, 0.0))
    s.persons([(1.0, 0.0, 0.0)])
    return s


@pytest.mark.parametrize("field", ["position", "orientation", "velocity"])
def test_one_drones_non_finite_pose_leaves_the_rest_of_the_fleet_served(field: str) -> None:
    """A non-finite pose hovers its own drone only: the drone far from everyone keeps its
    platform speed (the non-finite test is per drone, not over the whole batch)."""
    s = _two_drones()
    if field == "position":
        s.fleet.position_m[0, 1] = math.nan
    elif field == "orientation":
        s.fleet.orientation_wxyz[0, 2] = math.inf
    else:
        s.fleet.velocity_mps[0, 0] = -math.inf
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.INPUT_NONFINITE and b.cap_mps[0] == 0.0
    assert not b.limited_velocity_mps[0].any()
    assert Binding(b.binding[1]) == Binding.PLATFORM and b.cap_mps[1] == 8.0
    assert b.limited_velocity_mps[1].tolist() == [8.0, 0.0, 0.0]
    assert np.isfinite(b.nearest_distance_m).all()
