"""Found by mutation testing (docs/mutation.md, issue 19 item 7): the per-drone fast path
(core/scalar.py), which the service runs, on the edges the random scenes of
test_scalar_equivalence.py do not reach. Each test decides through the fast path, checks the
behaviour itself, and holds the answer equal, bit for bit, to the vectorized core's.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from profiles.models import AltitudeBands, Policy, Zone
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide_vectorized
from supervisor.core.inputs import Detections, Person, Pose
from supervisor.core.reasons import Binding, Flag
from supervisor.core.scalar import _separation, decide_scalar
from supervisor.core.scalar_tables import tables_of
from supervisor.core.separation import separation_cap_mps
from tests.core.fleet_builders import NOW_NS, Scene, model


def _same(a: DecisionBatch, b: DecisionBatch) -> None:
    for f in dataclasses.fields(DecisionBatch):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert x.tobytes() == y.tobytes(), f"{f.name}: {x} != {y}"
        else:
            assert x == y, f.name


def _fast(s: Scene, now_ns: int = NOW_NS, rows: list[int] | None = None) -> DecisionBatch:
    """The fast path's batch, checked equal to the vectorized core's."""
    persons = s.det.snapshot(now_ns)
    idx = rows if rows is not None else list(range(len(s.fleet)))
    fast = decide_scalar(s.model, s.fleet, persons, now_ns, s.timeouts, idx)
    assert fast is not None
    _same(fast, decide_vectorized(s.model, s.fleet, persons, now_ns, s.timeouts, idx))
    return fast


def test_two_persons_at_the_same_distance_the_first_is_named_and_its_height_used() -> None:
    """np.argmin takes the first of equal distances; the fast path must too. The two persons
    differ in height, so under height-scaled bands the choice also changes the region."""
    pol = Policy(id="alt", region_selection=AltitudeBands(margin_m=0.0))
    s = Scene(model(pol), 1)
    s.pose(0, (0.0, 0.0, 1.0))
    s.command(0, (8.0, 0.0, 0.0))
    people = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0))  # both 1 m away
    s.det.apply(
        Detections(
            "cam",
            NOW_NS,
            (
                Person("tall", people[0], height_m=2.0),
                Person("short", people[1], height_m=1.0),
            ),
        ),
        NOW_NS,
    )
    b = _fast(s)
    assert b.row(0).nearest_person_id == "tall"
    assert b.flags[0] & Flag.PERSON_HEIGHT_SCALED


@pytest.mark.parametrize("z", [0.0, 2.0])
def test_a_drone_exactly_on_a_zone_floor_or_ceiling_is_inside_it(z: float) -> None:
    """The zone's z range is closed at both ends, as in the vectorized core: a drone at exactly
    the ceiling of a slow zone gets the zone's limit."""
    zone = Zone(
        id="slow",
        polygon_xy_m=((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)),
        z_range_m=(0.0, 2.0),
        speed_limit_mps=0.5,
    )
    s = Scene(model(Policy(id="z", zones=(zone,))), 1)
    s.pose(0, (0.0, 0.0, z))
    s.command(0, (3.0, 0.0, 0.0))
    s.persons([(30.0, 0.0, 0.0)])
    b = _fast(s)
    assert Binding(b.binding[0]) == Binding.ZONE and b.cap_mps[0] == 0.5
    assert b.row(0).zone_id == "slow"
    assert np.linalg.norm(b.limited_velocity_mps[0]) <= 0.5


def test_a_zone_limit_equal_to_the_other_caps_is_named_as_binding() -> None:
    """At a tie, the zone is the reason (`zone_cap <= min(platform, best)`), as in the
    vectorized core: here the zone's limit equals the platform's maximum."""
    zone = Zone(
        id="hall",
        polygon_xy_m=((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)),
        speed_limit_mps=8.0,
    )
    s = Scene(model(Policy(id="z", zones=(zone,))), 1)
    s.pose(0, (0.0, 0.0, 1.0))
    s.command(0, (9.0, 0.0, 0.0))
    s.persons([(300.0, 0.0, 0.0)])
    b = _fast(s)
    assert b.platform_cap_mps[0] == 8.0 and b.zone_cap_mps[0] == 8.0
    assert Binding(b.binding[0]) == Binding.ZONE and b.row(0).zone_id == "hall"


@pytest.mark.parametrize("which", ["pose", "command"])
def test_an_input_exactly_its_timeout_old_is_still_fresh(which: str) -> None:
    """Stale means older than the timeout (`age > timeout`), as in the vectorized core: at
    exactly the timeout the command is forwarded, one nanosecond later the drone hovers."""
    s = Scene(model(), 1)
    s.persons([(30.0, 0.0, 0.0)])
    timeout = s.timeouts.pose_ns if which == "pose" else s.timeouts.command_ns
    stamp = NOW_NS - timeout
    s.pose(0, (0.0, 0.0, 1.0), stamp_ns=stamp if which == "pose" else NOW_NS)
    s.command(0, (1.0, 0.0, 0.0), stamp_ns=stamp if which == "command" else NOW_NS)
    s.persons([(30.0, 0.0, 0.0)], stamp_ns=stamp)  # the source itself is fresh at both times
    fresh = _fast(s)
    assert Binding(fresh.binding[0]) == Binding.PLATFORM
    assert fresh.limited_velocity_mps[0].tolist() == [1.0, 0.0, 0.0]
    stale = _fast(s, NOW_NS + 1)
    expect = Binding.POSE_STALE if which == "pose" else Binding.COMMAND_STALE
    assert Binding(stale.binding[0]) == expect
    assert not stale.limited_velocity_mps[0].any()


# tilt_deg of (1, QX_50, 0, 0) is exactly 50.0 degrees, the fleet_builders airframe's last
# measured model (45 degrees) plus TILT_TOLERANCE_DEG: found by a search over the ulps of qx.
QX_50 = 0.46630765815499853


def test_a_tilt_exactly_at_the_tolerance_past_the_last_model_is_not_extrapolated() -> None:
    """Beyond the measured range means more than TILT_TOLERANCE_DEG past it: at exactly 50
    degrees the 45-degree model alone brackets the tilt; one ulp further every model is a
    candidate and the decision says the orientation was extrapolated."""
    s = Scene(model(Policy(id="bench", impact_model="bench")), 1)
    s.command(0, (8.0, 0.0, 0.0))
    s.persons([(1.0, 0.0, 0.0)])
    s.pose(0, (0.0, 0.0, 1.2), quat=(1.0, QX_50, 0.0, 0.0))
    at = _fast(s)
    assert at.tilt_deg[0] == 50.0
    assert not at.flags[0] & Flag.ORIENTATION_EXTRAPOLATED
    assert at.model_index[0] == 1 and at.impact_tilt_deg[0] == 45.0
    s.pose(0, (0.0, 0.0, 1.2), quat=(1.0, math.nextafter(QX_50, 1.0), 0.0, 0.0))
    past = _fast(s)
    assert past.tilt_deg[0] > 50.0
    assert past.flags[0] & Flag.ORIENTATION_EXTRAPOLATED


POLICIES = [
    Policy(id="zero", response_latency_s=0.0, margin_m=0.0, human_speed_mps=0.0),
    Policy(id="base"),
    Policy(id="walk", response_latency_s=0.15, margin_m=0.3, human_speed_mps=1.6),
]


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: p.id)
def test_the_fast_separation_cap_is_separation_cap_mps_bit_for_bit(policy: Policy) -> None:
    """scalar._separation against separation.separation_cap_mps on the distances where the
    solve changes form: 0, subnormal (T_q = v_h = C = 0: the discriminant underflows and the
    root's denominator is 0), exactly the distance where the constant term is 0 (a cap of
    +0.0, not -0.0), their neighbours, large, beyond MAX_DISTANCE_M, and +inf."""
    cap_model = model(policy)
    var = tables_of(cap_model).variants[0]
    decel = float(cap_model.max_decel_mps2[0])
    edge = policy.margin_m + policy.human_speed_mps * policy.response_latency_s
    ds = [0.0, 5e-324, 1e-320, 2.2250738585072014e-308, 1e-300, edge, 1.0, 50.0, 1e6]
    ds += [math.nextafter(edge, math.inf), math.nextafter(edge, -math.inf), 1e300, math.inf]
    for d in ds:
        fast = _separation(d, var, decel)
        ref = separation_cap_mps(
            np.array([d]),
            policy.response_latency_s,
            decel,
            policy.margin_m,
            policy.human_speed_mps,
        )[0]
        assert np.float64(fast).tobytes() == np.float64(ref).tobytes(), (d, fast, ref)
        assert fast >= 0.0 and not math.isnan(fast)


def test_rows_given_as_a_range_that_is_not_the_whole_fleet() -> None:
    """`rows` is any sequence of indices: a range short of the whole fleet decides only its
    drones (the whole-fleet read is taken only for exactly range(len(fleet)))."""
    s = Scene(model(), 4)
    s.persons([(1.0, 0.0, 0.0)])
    for i in range(4):
        s.pose(i, (3.0 * i, 0.0, 1.2))
        s.command(i, (8.0, 0.0, 0.0))
    persons = s.det.snapshot(NOW_NS)
    whole = _fast(s)
    part = decide_scalar(s.model, s.fleet, persons, NOW_NS, s.timeouts, range(1, 3))
    assert part is not None and part.drone_ids == ("d1", "d2")
    _same(part, decide_vectorized(s.model, s.fleet, persons, NOW_NS, s.timeouts, [1, 2]))
    assert part.cap_mps.tolist() == whole.cap_mps[1:3].tolist()


def test_a_yawed_and_tilted_drone_has_the_tilt_of_its_quaternion() -> None:
    """A real drone has a heading: its quaternion's z component is not 0 (the random scenes
    of test_scalar_equivalence.py tilt about horizontal axes only). A 30-degree tilt under a
    heading of 100 degrees is a 30-degree tilt."""
    tilt, yaw = math.radians(30.0), math.radians(100.0)
    tilt_q = (math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0)  # about x
    yaw_q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))  # about z
    w1, x1, y1, z1 = yaw_q
    w2, x2, y2, z2 = tilt_q
    q = (  # yaw_q * tilt_q
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )
    assert abs(q[3]) > 0.5
    s = Scene(model(Policy(id="bench", impact_model="bench")), 1)
    s.command(0, (8.0, 0.0, 0.0))
    s.persons([(1.0, 0.0, 0.0)])
    s.pose(0, (0.0, 0.0, 1.2), quat=q)
    b = _fast(s)
    assert b.tilt_deg[0] == pytest.approx(30.0, abs=1e-9)


def test_a_quaternion_at_exactly_the_degenerate_norm_is_left_to_the_vectorized_core() -> None:
    """|q|^2 must exceed MIN_QUAT_NORM2 (1e-12, exactly (1e-6)^2): at exactly that norm the
    fast path does not decide, and the drone hovers with its input called non-finite."""
    s = Scene(model(), 1)
    s.command(0, (1.0, 0.0, 0.0))
    s.persons([(30.0, 0.0, 0.0)])
    s.fleet.apply_pose(
        Pose("d0", NOW_NS, (0.0, 0.0, 1.0), (1e-6, 0.0, 0.0, 0.0), (0.0,) * 3), NOW_NS
    )
    assert s.fleet.orientation_wxyz[0].tolist() == [1e-6, 0.0, 0.0, 0.0]
    persons = s.det.snapshot(NOW_NS)
    assert decide_scalar(s.model, s.fleet, persons, NOW_NS, s.timeouts, [0]) is None
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.INPUT_NONFINITE and b.cap_mps[0] == 0.0
    assert not b.limited_velocity_mps[0].any()
