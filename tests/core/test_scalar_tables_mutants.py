"""Found by mutation testing (scalar_tables.py, issue 19): the fast path's lookup tables held
to the vectorized core on scenes chosen independently of the tables themselves.

The band-bound test of test_scalar_equivalence.py probes the cell edges the tables compute, so
a table whose bounds are wrong moves its probes along with it; here drones sweep every altitude
on a 5 mm grid. And no zone in the equivalence scenes was non-convex, so no ray crossed three
edges."""

from __future__ import annotations

import numpy as np
import pytest

from profiles.models import Policy, Zone
from supervisor.core import scalar_tables
from supervisor.core.capmodel import Timeouts
from supervisor.core.engine import decide_vectorized
from supervisor.core.inputs import Detections, Person
from supervisor.core.scalar import decide_scalar
from supervisor.core.state import DetectionState, FleetState, Source
from tests.core.fleet_builders import NOW_NS, airframe, model
from tests.core.test_scalar_equivalence import MODELS, _assert_same


@pytest.fixture(autouse=True)
def _tables_built_here() -> None:
    """The fast path's tables are cached per model for the process: built afresh here, so what
    these tests hold covers how they are built (mutmut maps a mutant to the tests that call
    its function, and with the cache only the first test of a session built them)."""
    scalar_tables._CACHE.clear()


def _persons(heights: tuple[float | None, ...]) -> object:
    det = DetectionState([Source("cam-a", 500_000_000)])
    people = tuple(
        Person(f"p{k}", (0.0, 3.0 * k, 0.0), height_m=h, position_sigma_m=0.1)
        for k, h in enumerate(heights)
    )
    det.apply(Detections("cam-a", NOW_NS, people), NOW_NS)
    return det.snapshot(NOW_NS)


def _fleet(positions: list[tuple[float, float, float]], airframe_index: int = 0) -> FleetState:
    fleet = FleetState([f"d{i}" for i in range(len(positions))], [airframe_index] * len(positions))
    for i, p in enumerate(positions):
        fleet.position_m[i] = p
        fleet.pose_stamp_ns[i] = fleet.cmd_stamp_ns[i] = NOW_NS
        fleet.cmd_velocity_mps[i] = (3.0, 0.0, 0.0)
    return fleet


@pytest.mark.parametrize("policy", sorted(MODELS))
@pytest.mark.parametrize(
    "heights", [(None,), (1.45,), (1.95, None)], ids=["unknown", "short", "tall"]
)
def test_every_altitude_decides_as_the_vectorized_core(policy: str, heights: tuple) -> None:
    m = MODELS[policy]
    persons = _persons(heights)
    zs = np.round(np.arange(-0.3, 3.6, 0.005), 4).tolist()
    for af in range(len(m.airframes)):
        for start in range(0, len(zs), 25):  # a batch small enough for the fast path
            fleet = _fleet([(0.4, 0.2, z) for z in zs[start : start + 25]], af)
            rows = list(range(len(fleet)))
            fast = decide_scalar(m, fleet, persons, NOW_NS, Timeouts(), rows)  # type: ignore[arg-type]
            assert fast is not None
            _assert_same(fast, decide_vectorized(m, fleet, persons, NOW_NS, Timeouts()))  # type: ignore[arg-type]


U_ZONE = Zone(
    id="u",  # a U open to the north: its arms x in [0, 2] and [4, 6], its base y in [0, 2]
    polygon_xy_m=(
        (0.0, 0.0),
        (6.0, 0.0),
        (6.0, 6.0),
        (4.0, 6.0),
        (4.0, 2.0),
        (2.0, 2.0),
        (2.0, 6.0),
        (0.0, 6.0),
    ),
    speed_limit_mps=0.5,
)


def test_a_non_convex_zone_holds_the_points_whose_ray_crosses_three_edges() -> None:
    """A point in the U's west arm (x = 1, y = 4): a ray towards +x crosses the arm's east edge,
    then both edges of the east arm: three crossings, inside. Between the arms: two, outside."""
    m = model(Policy(id="u", zones=(U_ZONE,)), [airframe()])
    persons = _persons(())
    pts = [(1.0, 4.0, 1.0), (3.0, 4.0, 1.0), (5.0, 4.0, 1.0), (3.0, 1.0, 1.0), (7.0, 4.0, 1.0)]
    fleet = _fleet(pts)
    fast = decide_scalar(m, fleet, persons, NOW_NS, Timeouts(), list(range(len(pts))))  # type: ignore[arg-type]
    assert fast is not None
    _assert_same(fast, decide_vectorized(m, fleet, persons, NOW_NS, Timeouts()))  # type: ignore[arg-type]
    assert fast.zone_index.tolist() == [0, -1, 0, 0, -1]
    assert fast.cap_mps.tolist()[0] == 0.5
