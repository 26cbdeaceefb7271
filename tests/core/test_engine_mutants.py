"""Found by mutation testing (docs/mutation.md, issue 19 item 7): the vectorized core
(core/engine.py) where the fast path does not go, so test_scalar_equivalence.py cannot pin it:
non-finite and degenerate inputs, which the fast path leaves to the vectorized core.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from profiles.models import Policy
from supervisor.core.reasons import Binding, Flag
from tests.core.fleet_builders import Scene, airframe, model
from tests.core.test_engine import near_far_scene


@pytest.mark.parametrize("field", ["position", "orientation", "velocity"])
def test_one_drones_non_finite_pose_leaves_the_rest_of_the_fleet_served(field: str) -> None:
    """A non-finite pose hovers its own drone only: the drone far from everyone keeps its
    platform speed (the non-finite test is per drone, not over the whole batch)."""
    s = near_far_scene()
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


def test_a_row_outside_the_closing_invariant_keeps_its_other_flags() -> None:
    """Under the closing-speed model (the vectorized core only), a drone already closing
    faster than admitted is flagged closing_outside *as well as* with what else holds: here
    a tilt beyond the measured impact models."""
    frame = airframe().model_copy(update={"max_accel_mps2": 15.0})
    pol = Policy(id="t", separation="closing", human_speed_mps=1.6)  # type: ignore[arg-type]
    s = Scene(model(pol, [frame]), 1)
    h = math.radians(70.0) / 2
    s.pose(0, (-3.0, 0.0, 1.3), quat=(math.cos(h), math.sin(h), 0.0, 0.0))
    s.fleet.velocity_mps[0] = (8.0, 0.0, 0.0)
    s.command(0, (8.0, 0.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    b = s.decide()
    assert b.flags[0] & Flag.CLOSING_OUTSIDE
    assert b.flags[0] & Flag.ORIENTATION_EXTRAPOLATED
    assert {"closing_outside", "orientation_extrapolated"} <= set(b.row(0).flags)
