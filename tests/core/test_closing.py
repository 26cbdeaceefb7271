"""The closing-speed separation model (policy separation = "closing"), decision by decision."""

from __future__ import annotations

import math

import numpy as np
import pytest

from profiles.models import Policy, PolicyOverrides, Zone
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.closing import limit_closing
from supervisor.core.decision import SAFETY_SHRINK
from supervisor.core.engine import decide, decide_vectorized
from supervisor.core.instants import Instant, decide_instants
from supervisor.core.reasons import Binding, Flag
from supervisor.core.scalar import decide_scalar
from supervisor.core.state import Source
from supervisor.service.caps_body import caps_body
from tests.core.fleet_builders import NOW_NS, Scene, airframe, model, regions

FRAME = airframe().model_copy(update={"max_accel_mps2": 15.0})


def _model(separation: str) -> CapModel:
    return model(Policy(id="t", separation=separation, human_speed_mps=1.6), [FRAME])  # type: ignore[arg-type]


SPEED, CLOSING = _model("speed"), _model("closing")


def _one(m: CapModel, pos, cmd, persons, velocity=(0.0, 0.0, 0.0)):
    s = Scene(m, 1)
    s.pose(0, pos)
    s.fleet.velocity_mps[0] = velocity
    s.command(0, cmd)
    s.persons(persons)
    return s.decide()


def test_a_tangential_pass_keeps_its_speed_under_closing_only() -> None:
    """A drone passing a person 4 m away at 8 m/s: the speed model slows it as if it flew at
    them; the closing model lets it pass, since nothing of its velocity closes on them."""
    args = ((0.0, -4.0, 1.3), (8.0, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    by_speed, by_closing = _one(SPEED, *args), _one(CLOSING, *args)
    assert by_speed.binding[0] == Binding.SEPARATION and by_speed.cap_mps[0] < 5.0
    assert by_closing.binding[0] == Binding.PLATFORM
    assert by_closing.limited_velocity_mps[0].tolist() == [8.0, 0.0, 0.0]


def test_the_closing_component_is_cut_and_the_rest_kept() -> None:
    b = _one(CLOSING, (-5.0, 0.0, 1.3), (6.0, 4.0, 0.0), [(0.0, 0.0, 0.0)])
    v = b.limited_velocity_mps[0]
    cap = float(b.closing_cap_mps[0])  # type: ignore[index]
    assert b.binding[0] == Binding.CLOSING and int(b.closing_person[0]) == 0  # type: ignore[index]
    assert 0.0 < cap < 6.0
    assert v[0] == pytest.approx(cap, rel=1e-9)  # towards the person: at the cap
    assert v[1] == 4.0 and v[2] == 0.0  # across: kept exactly
    row = b.row(0)
    assert row.closing_person_id == "p0" and row.closing_cap_mps == pytest.approx(cap)
    assert "closing-speed cap" in row.reason and "cam/p0" in row.reason
    body = caps_body(b, 0, "sup", 1)
    assert body["binding"] == "closing" and body["separation_model"] == "closing"
    assert body["closing"] == {"source": "cam", "id": "p0", "cap_mps": cap}


def test_every_person_counts_not_only_the_nearest() -> None:
    """The nearest person is beside the lane; the command flies at a farther one."""
    persons = [(0.0, 3.0, 0.0), (7.0, 0.0, 0.0)]
    b = _one(CLOSING, (0.0, 0.0, 1.3), (8.0, 0.0, 0.0), persons)
    assert int(b.nearest_person[0]) == 0
    assert b.binding[0] == Binding.CLOSING and int(b.closing_person[0]) == 1  # type: ignore[index]
    assert b.limited_velocity_mps[0][0] < 8.0


def test_several_persons_each_within_their_cap() -> None:
    persons = [(6.0, 2.0, 0.0), (6.0, -2.0, 0.0), (-4.0, 0.0, 0.0)]
    b = _one(CLOSING, (0.0, 0.0, 1.3), (8.0, 0.5, 0.0), persons)
    v = b.limited_velocity_mps[0]
    s = Scene(CLOSING, 1)
    s.pose(0, (0.0, 0.0, 1.3))
    s.command(0, (float(v[0]), float(v[1]), float(v[2])))
    s.persons(persons)
    again = s.decide()  # the limited command is itself admitted: a fixed point
    assert np.allclose(again.limited_velocity_mps[0], v, rtol=1e-9, atol=1e-12)


def test_near_a_person_the_whole_speed_is_limited_as_today() -> None:
    """Within reach the force cap binds the whole speed, whatever the direction."""
    args = ((0.0, -1.3, 1.3), (5.0, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    by_speed, by_closing = _one(SPEED, *args), _one(CLOSING, *args)
    assert by_speed.binding[0] == by_closing.binding[0] == Binding.FORCE
    assert by_closing.cap_mps[0] == by_speed.cap_mps[0] == by_speed.force_cap_mps[0]
    assert np.array_equal(by_closing.limited_velocity_mps, by_speed.limited_velocity_mps)


def test_a_fast_tangential_drone_is_slowed_before_a_person_can_reach_it() -> None:
    """Passing 2.5 m from a person at 8 m/s: closing nothing, but the person could walk into
    it before it is down to the force cap, so its whole speed is limited (separation)."""
    b = _one(CLOSING, (0.0, -2.5, 1.3), (8.0, 0.0, 0.0), [(0.0, 0.0, 0.0)], (8.0, 0.0, 0.0))
    assert b.binding[0] == Binding.SEPARATION
    assert b.force_cap_mps[0] < b.cap_mps[0] < 8.0


def test_closing_faster_than_admitted_is_flagged_and_removed() -> None:
    b = _one(CLOSING, (-3.0, 0.0, 1.3), (8.0, 0.0, 0.0), [(0.0, 0.0, 0.0)], (8.0, 0.0, 0.0))
    assert b.flags[0] & Flag.CLOSING_OUTSIDE
    assert b.limited_velocity_mps[0][0] == 0.0  # nothing more towards the person
    assert "closing_outside" in b.row(0).flags


def test_a_stale_source_gives_the_force_cap_as_under_the_speed_model() -> None:
    for m in (SPEED, CLOSING):
        s = Scene(m, 1, sources=[Source("cam", 500_000_000), Source("quiet", 500_000_000)])
        s.pose(0, (0.0, -6.0, 1.3))
        s.command(0, (8.0, 0.0, 0.0))
        s.persons([(0.0, 0.0, 0.0)])
        b = s.decide()
        assert b.binding[0] == Binding.FORCE and b.cap_mps[0] == b.force_cap_mps[0]
        assert b.stale_source[0] == 1


def test_the_fast_path_leaves_closing_to_the_vectorized_core() -> None:
    s = Scene(CLOSING, 2)
    for i in range(2):
        s.pose(i, (-5.0 + i, 0.5 * i, 1.3))
        s.command(i, (6.0, 1.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    snap = s.det.snapshot(NOW_NS)
    assert decide_scalar(CLOSING, s.fleet, snap, NOW_NS, s.timeouts, [0, 1]) is None
    a = decide(CLOSING, s.fleet, snap, NOW_NS, s.timeouts)
    b = decide_vectorized(CLOSING, s.fleet, snap, NOW_NS, s.timeouts)
    assert np.array_equal(a.limited_velocity_mps, b.limited_velocity_mps)


def test_stacked_instants_decide_as_one_call_each() -> None:
    """Replay stacks instants: each drone sees only its own instant's persons."""
    instants = []
    for k, person in enumerate([(0.0, 0.0, 0.0), (-4.5, 2.0, 0.0)]):
        s = Scene(CLOSING, 2)
        for i in range(2):
            s.pose(i, (-5.0 + i, 0.5 * i, 1.3), stamp_ns=NOW_NS + k)
            s.command(i, (6.0, 1.0, 0.0), stamp_ns=NOW_NS + k)
        s.persons([person, (3.0, 1.0, 0.0)][: k + 1], stamp_ns=NOW_NS + k)
        instants.append(Instant(s.fleet.copy(), s.det.snapshot(NOW_NS + k), NOW_NS + k))
    stacked = decide_instants(CLOSING, instants, Timeouts())
    for inst, got in zip(instants, stacked, strict=True):
        alone = decide_vectorized(CLOSING, inst.fleet, inst.persons, inst.now_ns, Timeouts())
        assert np.array_equal(got.limited_velocity_mps, alone.limited_velocity_mps)
        assert np.array_equal(got.binding, alone.binding)
        assert np.array_equal(got.closing_person, alone.closing_person)  # type: ignore[arg-type]
        assert [r.reason for r in got.rows()] == [r.reason for r in alone.rows()]


def test_the_closing_model_needs_the_airframes_acceleration() -> None:
    with pytest.raises(ValueError, match=r"max_accel_mps2.*testframe"):
        CapModel([airframe()], regions(), Policy(id="t", separation="closing"))


def test_the_speed_model_batch_has_no_closing_columns() -> None:
    b = _one(SPEED, (0.0, -4.0, 1.3), (8.0, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    assert b.closing_person is None and b.separation_model == "speed"
    assert b.row(0).to_dict()["closing"] is None
    assert math.isinf(b.closing_of(0)[1])


def test_a_zone_can_choose_the_closing_model() -> None:
    hall = Zone(
        id="hall",
        polygon_xy_m=((-20.0, -20.0), (20.0, -20.0), (20.0, 0.0), (-20.0, 0.0)),
        overrides=PolicyOverrides(separation="closing"),
    )
    m = model(Policy(id="z", human_speed_mps=1.6, zones=(hall,)), [FRAME])
    s = Scene(m, 2)
    s.pose(0, (0.0, -4.0, 1.3))  # in the hall: closing
    s.pose(1, (0.0, 4.0, 1.3))  # outside: speed
    for i in range(2):
        s.command(i, (8.0, 0.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    b = s.decide()
    assert [b.separation_of(i) for i in range(2)] == ["closing", "speed"]
    assert b.limited_velocity_mps[0].tolist() == [8.0, 0.0, 0.0]
    assert b.binding[1] == Binding.SEPARATION and b.limited_velocity_mps[1][0] < 5.0
    assert caps_body(b, 1, "s", 1)["separation_model"] == "speed"


def test_a_zone_limit_that_cuts_further_stays_the_binding() -> None:
    """A fast drone passing a person, commanded at them, inside a no-fly zone: the closing
    component is cut (the person is named), then the zone's 0 m/s binds the output."""
    nofly = Zone(
        id="nofly", polygon_xy_m=((-9.0, -9.0), (9.0, -9.0), (9.0, 9.0)), speed_limit_mps=0.0
    )
    m = model(Policy(id="z", separation="closing", human_speed_mps=1.6, zones=(nofly,)), [FRAME])
    b = _one(m, (0.0, -4.0, 1.3), (0.0, 6.0, 0.0), [(0.0, 0.0, 0.0)], (8.0, 0.0, 0.0))
    assert b.binding[0] == Binding.ZONE and b.limited_velocity_mps[0].tolist() == [0.0, 0.0, 0.0]
    assert int(b.closing_person[0]) == 0  # type: ignore[index]


WINDOW_S, ACCEL, DECEL, V_H = 0.1 + 0.02, 15.0, 15.0, 1.6  # T_q + P, FRAME's, the policy's


def _admitted_mps(gap_m: float, speed_mps: float, force_cap_mps: float) -> float:
    """c_allow (docs/closing.md) for a drone whose speed at the end of the window is speed_mps."""
    brake_s = max(speed_mps - force_cap_mps, 0.0) / DECEL
    return gap_m / (WINDOW_S + brake_s) - (V_H + ACCEL * WINDOW_S)


def _fixed_point_mps(gap_m: float, across_mps: float, force_cap_mps: float) -> float:
    """By bisection, the c with c = c_allow(t + c): the closing speed admitted at the speed
    t + c that a command cut to it stays within (t: its speed across the person's line)."""
    lo, hi = 0.0, 20.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        ok = _admitted_mps(gap_m, across_mps + mid, force_cap_mps) > mid
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


@pytest.mark.parametrize("across", [4.0, 6.0])
def test_a_fast_command_is_cut_to_the_closing_speed_its_own_speed_admits(across: float) -> None:
    """Found by mutation testing: no test pinned the refined cut (`_fixed_point`), only that a
    cut happened. A command faster than the platform max (8 m/s) towards and across a person
    5 m away is first cut as if it kept flying at 8 m/s; where the fixed point of
    c = c_allow(t + c) has t + c below 8 m/s (across 4 m/s) the cut is refined to it, else
    (across 6 m/s) the first cut stands. Both computed here from the formula."""
    b = _one(CLOSING, (-5.0, 0.0, 1.3), (12.0, across, 0.0), [(0.0, 0.0, 0.0)])
    assert b.binding[0] == Binding.CLOSING and b.cap_mps[0] == 8.0
    force, gap = float(b.force_cap_mps[0]), 5.0 - 1.2
    c_fix = _fixed_point_mps(gap, across, force)
    want = c_fix if across + c_fix < 8.0 else _admitted_mps(gap, 8.0, force)
    assert (across + c_fix < 8.0) == (across == 4.0)
    v = b.limited_velocity_mps[0]
    assert v[0] == pytest.approx(want * SAFETY_SHRINK, rel=1e-12)
    assert v[1] == across and v[2] == 0.0


# Found by mutation testing (the tests below): every test drone flew at a person's head height
# with fresh detections and no reported person speed, and never with nobody in view, so the
# vertical term of the distance, the person's walk since the frame, their reported speed and
# the no-person case of the whole-speed cap were not pinned.


def _cut(m: CapModel, pos, cmd, stamp_ns: int = NOW_NS, **person: object) -> np.ndarray:
    s = Scene(m, 1)
    s.pose(0, pos)
    s.command(0, cmd)
    s.persons([(0.0, 0.0, 0.0)], stamp_ns=stamp_ns, **person)  # type: ignore[arg-type]
    b = s.decide()
    assert b.binding[0] == Binding.CLOSING
    return b.limited_velocity_mps[0]


def test_the_cut_does_not_depend_on_the_direction_of_approach_to_the_head() -> None:
    """The top of a 1.75 m person's head, approached at 5 m/s from 2.83 m: level with it, or
    from 45° above. The same distance and closing speed give the same cut, rotated."""
    r, s = 2.0 * math.sqrt(2.0), 5.0
    level = _cut(CLOSING, (-r, 0.0, 1.75), (s, 0.0, 0.0))
    above = _cut(CLOSING, (-2.0, 0.0, 3.75), (s / math.sqrt(2.0), 0.0, -s / math.sqrt(2.0)))
    assert 0.0 < level[0] < s and level[1] == level[2] == 0.0
    assert np.linalg.norm(above) == pytest.approx(level[0], rel=1e-12)
    assert above[0] == pytest.approx(-above[2], rel=1e-12)


def test_a_person_seen_earlier_may_have_walked_closer() -> None:
    """A frame 0.1 s old: the person may be 1.6 m/s × 0.1 s = 0.16 m closer than seen."""
    aged = _cut(CLOSING, (-5.0, 0.0, 1.3), (8.0, 0.0, 0.0), stamp_ns=NOW_NS - 100_000_000)
    closer = _cut(CLOSING, (-5.0 + 0.16, 0.0, 1.3), (8.0, 0.0, 0.0))
    assert aged[0] == pytest.approx(closer[0], rel=1e-12)
    assert aged[0] < _cut(CLOSING, (-5.0, 0.0, 1.3), (8.0, 0.0, 0.0))[0]


def test_a_persons_reported_speed_counts_where_it_is_above_the_policys() -> None:
    def closing_model(human_speed_mps: float) -> CapModel:
        return model(Policy(id="t", separation="closing", human_speed_mps=human_speed_mps), [FRAME])  # type: ignore[arg-type]

    args = ((-5.0, 0.0, 1.3), (8.0, 0.0, 0.0))
    slow, faster = closing_model(0.5), closing_model(1.0)
    assert _cut(slow, *args)[0] > _cut(faster, *args)[0]  # the policy's v_h, unreported
    reported = _cut(slow, *args, velocity_mps=(0.0, 3.0, 0.0))
    assert reported[0] == _cut(closing_model(3.0), *args)[0]
    assert _cut(faster, *args, velocity_mps=(0.0, 0.2, 0.0))[0] == _cut(faster, *args)[0]


def test_with_nobody_in_view_the_closing_model_lets_the_command_through() -> None:
    s = Scene(CLOSING, 1)
    s.pose(0, (0.0, 0.0, 1.3))
    s.command(0, (3.0, 4.0, 0.0))
    s.persons([])  # the source looked and saw nobody
    b = s.decide()
    assert b.binding[0] == Binding.PLATFORM and b.cap_mps[0] == 8.0
    assert b.limited_velocity_mps[0].tolist() == [3.0, 4.0, 0.0]
    assert int(b.closing_person[0]) == -1  # type: ignore[index]


def test_within_a_metre_of_a_person_the_closing_component_is_still_cut() -> None:
    """Found by mutation testing: every test person was over a metre away. With a 0.2 m
    margin, 0.8 m from a person, a command at 2.5 m/s straight at them (above the 1.70 m/s
    force cap) is cut to c_allow = 0.6 / (0.12 + (2.5 - f) / 15) - 3.4 ≈ 0.067 m/s."""
    near = model(Policy(id="t", separation="closing", human_speed_mps=1.6, margin_m=0.2), [FRAME])  # type: ignore[arg-type]
    b = _one(near, (-0.8, 0.0, 1.3), (2.5, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    f = float(b.force_cap_mps[0])
    want = 0.6 / (0.12 + (2.5 - f) / 15.0) - 3.4
    assert b.binding[0] == Binding.CLOSING
    assert b.limited_velocity_mps[0].tolist() == pytest.approx([want, 0.0, 0.0], rel=1e-9)


def test_a_command_within_the_force_cap_is_not_cut_towards_a_person() -> None:
    """Found by mutation testing. 1.5 m from a person (0.3 m beyond the margin) a command at
    1 m/s straight at them is below the 1.70 m/s force cap: any contact it can make is within
    the limit, so the closing model leaves it alone (the force cap binds the speed)."""
    b = _one(CLOSING, (-1.5, 0.0, 1.3), (1.0, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    assert b.binding[0] == Binding.FORCE and b.cap_mps[0] == b.force_cap_mps[0] > 1.0
    assert b.limited_velocity_mps[0].tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_the_person_named_is_the_one_whose_excess_was_largest(order: tuple[int, int]) -> None:
    """Found by mutation testing: with several persons cut, the decision names the one the
    command closed on fastest beyond their cap, in whichever order the detector lists them:
    here the one 4 m straight ahead (excess about 3 m/s), not the one 3 m away at 70° whose
    cap is 0 (excess about 1.7 m/s once the first cut is made)."""
    ahead, aside = (4.0, 0.0, 0.0), (1.026, 2.819, 0.0)
    persons = [(ahead, aside)[i] for i in order]
    b = _one(CLOSING, (0.0, 0.0, 1.3), (8.0, 0.0, 0.0), persons)
    assert b.binding[0] == Binding.CLOSING
    assert int(b.closing_person[0]) == persons.index(ahead)  # type: ignore[index]


def test_the_cut_stays_strictly_below_the_admitted_closing_speed() -> None:
    """Found by mutation testing: the cut is c_allow shrunk by SAFETY_SHRINK (1 - 1e-12) so
    that rounding never puts it above; no test told the shrunk value from the unshrunk one."""
    near = model(Policy(id="t", separation="closing", human_speed_mps=1.6, margin_m=0.2), [FRAME])  # type: ignore[arg-type]
    b = _one(near, (-0.8, 0.0, 1.3), (2.5, 0.0, 0.0), [(0.0, 0.0, 0.0)])
    admitted = 0.6 / (0.12 + (2.5 - float(b.force_cap_mps[0])) / 15.0) - 3.4
    assert b.limited_velocity_mps[0][0] < admitted
    assert b.limited_velocity_mps[0][0] == pytest.approx(admitted * SAFETY_SHRINK, rel=1e-14)


@pytest.mark.parametrize("model_", [SPEED, CLOSING], ids=["speed", "closing"])
def test_the_first_source_stale_gives_the_force_cap_too(model_: CapModel) -> None:
    """Found by mutation testing: the stale source was always the second one listed, so a
    test of `stale_source > 0` for "a stale source covers the drone" could not fail."""
    s = Scene(model_, 1, sources=[Source("quiet", 500_000_000), Source("cam", 500_000_000)])
    s.pose(0, (0.0, -6.0, 1.3))
    s.command(0, (8.0, 0.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    b = s.decide()
    assert b.stale_source[0] == 0
    assert b.binding[0] == Binding.FORCE and b.cap_mps[0] == b.force_cap_mps[0]
    assert np.linalg.norm(b.limited_velocity_mps[0]) <= b.force_cap_mps[0]


def test_outside_a_closing_zone_the_speed_model_alone_limits() -> None:
    """Found by mutation testing: no drone under the speed model flew towards a person next to
    a closing-model zone. Outside the hall the whole command is scaled down (its direction
    kept), not cut towards the person as inside."""
    hall = Zone(
        id="hall",
        polygon_xy_m=((-20.0, -20.0), (20.0, -20.0), (20.0, -2.0), (-20.0, -2.0)),
        overrides=PolicyOverrides(separation="closing"),
    )
    m = model(Policy(id="z", human_speed_mps=1.6, zones=(hall,)), [FRAME])
    s = Scene(m, 2)
    s.pose(0, (0.0, -5.0, 1.3))  # in the hall: closing, flying across
    s.pose(1, (0.0, 4.0, 1.3))  # outside: speed, flying at the person and across
    s.command(0, (8.0, 0.0, 0.0))
    s.command(1, (3.0, -6.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    b = s.decide()
    assert [b.separation_of(i) for i in range(2)] == ["closing", "speed"]
    v = b.limited_velocity_mps[1]
    assert b.binding[1] in (Binding.SEPARATION, Binding.FORCE) and np.linalg.norm(v) < 5.0
    assert v[0] * -6.0 == pytest.approx(v[1] * 3.0, rel=1e-12)  # parallel to the command


# Found by mutation testing (the tests below, issue 19): the rescaling pass of `limit_closing`,
# the person and cap named after a refined cut, and on which rows `closing_outside` is set were
# gaps: each mutant of them passed every test. The rescale is not a rounding repair: cutting a
# command towards one person raises its component towards another whenever the two directions
# make an obtuse angle, and without it the drone below closed on the first at 1.98 m/s against a
# cap of 1.46 (and in other scenes at 3.8 m/s against a cap of 0).


def _towards(v: np.ndarray, drone_xy: tuple[float, float], person_xy: tuple[float, float]) -> float:
    """A command's component towards a person whose nearest point is level with the drone
    (a drone at 1.3 m, within their height): along the horizontal line between them."""
    d = np.array([person_xy[0] - drone_xy[0], person_xy[1] - drone_xy[1], 0.0])
    return float(v @ (d / np.linalg.norm(d)))


def test_cutting_towards_one_person_never_raises_the_closing_speed_on_another() -> None:
    """limit_closing alone, exact: person 1 straight ahead (+x), person 2 at 127° from them;
    the command (1, 1, 0) closes on both beyond their cap of 0.2. The cut towards person 1
    leaves (0.2, 1); the cut towards person 2 then adds 0.29 towards person 1 again; the
    rescale scales the whole command down until person 1's component is at its cap."""
    e1, e2 = (1.0, 0.0, 0.0), (-0.6, 0.8, 0.0)
    unit = np.array([[e1, e2]])
    lim = 0.2 * SAFETY_SHRINK
    out, who, cap = limit_closing(np.array([[1.0, 1.0, 0.0]]), unit, np.array([[0.2, 0.2]]))
    seq = np.array([lim, 1.0, 0.0])  # after the cut towards person 1 ...
    seq = seq - (seq @ np.array(e2) - lim) * np.array(e2)  # ... and towards person 2
    assert seq @ np.array(e1) > 0.48  # what the sequential cuts alone would let through
    c = unit[0] @ out[0]
    assert c[0] == pytest.approx(lim, rel=1e-12) and c[1] < lim  # at the cap, not below it
    assert out[0] == pytest.approx(seq * (lim / (seq @ np.array(e1))), rel=1e-12)
    assert int(who[0]) == 0 and float(cap[0]) == lim  # the larger excess: 0.8 against 0.48


def test_a_drone_between_two_persons_closes_on_neither_beyond_their_cap() -> None:
    """The same geometry in a decision: persons 3 m away at +x and at 127° from it, the
    command (4, 4, 0) closing on both. The limited command is at the named person's cap and
    admitted as it stands (deciding it again changes nothing)."""
    persons = [(3.0, 0.0, 0.0), (-1.8, 2.4, 0.0)]
    b = _one(CLOSING, (0.0, 0.0, 1.3), (4.0, 4.0, 0.0), persons)
    assert b.binding[0] == Binding.CLOSING and int(b.closing_person[0]) == 0  # type: ignore[index]
    cap = float(b.closing_cap_mps[0])  # type: ignore[index]
    v = b.limited_velocity_mps[0]
    assert 0.0 < cap < 4.0
    assert _towards(v, (0.0, 0.0), (3.0, 0.0)) == pytest.approx(cap, rel=1e-12)
    again = _one(CLOSING, (0.0, 0.0, 1.3), tuple(float(x) for x in v), persons)
    assert np.allclose(again.limited_velocity_mps[0], v, rtol=1e-9, atol=1e-12)


def test_after_a_refined_cut_the_decision_names_the_person_and_cap_that_bound() -> None:
    """Two persons ahead, 6.6 m and 4.1 m away, a 11.6 m/s command: the first cut (at the
    8 m/s the drone may still have) names the far person; refined at the slower speed the cut
    command keeps, the near one binds, and the decision names them with their cap, the
    limited command's component towards them."""
    far, near = (6.603, 0.658), (3.997, 0.747)
    b = _one(CLOSING, (0.0, 0.0, 1.3), (11.462, 1.574, 0.0), [(*far, 0.0), (*near, 0.0)])
    assert b.binding[0] == Binding.CLOSING
    assert int(b.closing_person[0]) == 1  # type: ignore[index]
    cap = float(b.closing_cap_mps[0])  # type: ignore[index]
    v = b.limited_velocity_mps[0]
    assert _towards(v, (0.0, 0.0), near) == pytest.approx(cap, rel=1e-9)


def test_closing_outside_is_set_on_the_rows_outside_only() -> None:
    """Two drones: one already closing at 8 m/s on a person 3 m ahead (outside the invariant),
    one at rest 20 m from them. Only the first is flagged."""
    s = Scene(CLOSING, 2)
    s.pose(0, (-3.0, 0.0, 1.3))
    s.fleet.velocity_mps[0] = (8.0, 0.0, 0.0)
    s.command(0, (8.0, 0.0, 0.0))
    s.pose(1, (0.0, 20.0, 1.3))
    s.command(1, (0.0, 1.0, 0.0))
    s.persons([(0.0, 0.0, 0.0)])
    b = s.decide()
    assert [bool(f & Flag.CLOSING_OUTSIDE) for f in b.flags] == [True, False]


def test_a_drone_flying_away_from_a_person_is_not_outside() -> None:
    """Moving away at 1 m/s from a person 2 m behind it: it closes on them at less than 0 m/s,
    which any admitted closing speed allows, however small."""
    b = _one(CLOSING, (0.0, 0.0, 1.3), (0.0, 3.0, 0.0), [(-2.0, 0.0, 0.0)], (1.0, 0.0, 0.0))
    assert not b.flags[0] & Flag.CLOSING_OUTSIDE


def test_outside_is_judged_against_the_refined_cut() -> None:
    """The refined-cut scene above (a 12 m/s command, 4 m/s of it across a person 5 m away),
    the drone already closing at 3.73 m/s: above the first cut's admitted 3.64 m/s but below
    the refined 3.81 that the decision keeps, so it is inside the invariant."""
    b = _one(CLOSING, (-5.0, 0.0, 1.3), (12.0, 4.0, 0.0), [(0.0, 0.0, 0.0)], (3.725, 0.0, 0.0))
    force = float(b.force_cap_mps[0])
    first, refined = _admitted_mps(3.8, 8.0, force), _fixed_point_mps(3.8, 4.0, force)
    assert first < 3.725 < refined
    assert float(b.closing_cap_mps[0]) == pytest.approx(refined * SAFETY_SHRINK, rel=1e-9)  # type: ignore[index]
    assert not b.flags[0] & Flag.CLOSING_OUTSIDE
