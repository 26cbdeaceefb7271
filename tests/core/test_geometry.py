"""The zone test and the distances at the far edges of float64: decided, without a warning."""

from __future__ import annotations

import numpy as np
import pytest

from profiles.models import Policy, Zone
from supervisor.core.engine import decide_vectorized
from supervisor.core.geometry import points_in_polygon, tilt_deg
from supervisor.core.reasons import Binding
from tests.core.fleet_builders import NOW_NS, Scene, airframe, model

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])


def test_a_point_far_beyond_every_edge_is_outside_without_an_overflow_warning() -> None:
    """The wire refuses such positions; the core, called directly, still answers them (pytest
    turns warnings into errors: an overflow on an edge not straddled used to raise here)."""
    far = np.array([[5.0, 1e308], [1e308, 5.0], [-1e308, -1e308], [5.0, -1e308]])
    assert not points_in_polygon(far, SQUARE).any()


def test_points_inside_and_outside_next_to_far_ones() -> None:
    xy = np.array([[5.0, 5.0], [5.0, 1e308], [9.999, 0.001], [10.001, 5.0], [1e308, 5.0]])
    assert points_in_polygon(xy, SQUARE).tolist() == [True, False, True, False, False]


FRAME = airframe().model_copy(update={"max_accel_mps2": 15.0})
SLOW = Zone(id="slow", polygon_xy_m=((-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)),
            speed_limit_mps=1.0)  # fmt: skip


@pytest.mark.parametrize("separation", ["speed", "closing"])
@pytest.mark.parametrize("y_m", [1e308, -1e308, 1e200])
@pytest.mark.parametrize("vectorized", [True, False], ids=["vectorized", "dispatched"])
def test_a_drone_astronomically_far_is_decided_like_any_far_drone(
    separation: str, y_m: float, vectorized: bool
) -> None:
    """Its distances overflow to +inf: no person limits it, it is outside the zone, and the
    drone beside the person is decided as without it; no overflow warning on the way."""
    m = model(Policy(id="t", separation=separation, zones=(SLOW,)), [FRAME])  # type: ignore[arg-type]
    s = Scene(m, 2)
    s.pose(0, (5.0, y_m, 1.3))
    s.pose(1, (0.0, 0.0, 1.3))
    for i in range(2):
        s.command(i, (3.0, 0.0, 0.0))
    s.persons([(0.0, 3.0, 0.0), (2.0, 1.0, 0.0)])
    snap = s.det.snapshot(NOW_NS)
    b = decide_vectorized(m, s.fleet, snap, NOW_NS, s.timeouts) if vectorized else s.decide()
    assert b.binding[0] == Binding.PLATFORM and b.nearest_distance_m[0] == np.inf
    assert b.zone_index[0] == -1 and b.limited_velocity_mps[0].tolist() == [3.0, 0.0, 0.0]
    alone = Scene(m, 1)
    alone.pose(0, (0.0, 0.0, 1.3))
    alone.command(0, (3.0, 0.0, 0.0))
    alone.persons([(0.0, 3.0, 0.0), (2.0, 1.0, 0.0)])
    a = alone.decide()
    assert b.binding[1] == a.binding[0] and b.cap_mps[1] == a.cap_mps[0]
    assert b.limited_velocity_mps[1].tolist() == a.limited_velocity_mps[0].tolist()


# Found by mutation testing (geometry.py, issue 19 item 7).


def test_a_float32_quaternion_is_tilted_in_float64() -> None:
    """A caller's float32 orientations give the float64 tilt of the same values, bit for bit:
    computed in float32 the tilts are off by up to ~2e-5 degrees, which can move a drone
    across an impact model's measured tilt (`x_tilt_deg__mutmut_3`, `_5`)."""
    q32 = np.random.default_rng(1).normal(size=(32, 4)).astype(np.float32)
    got = tilt_deg(q32)
    want = tilt_deg(q32.astype(np.float64))
    assert got.dtype == np.float64
    assert got.tobytes() == want.tobytes()
