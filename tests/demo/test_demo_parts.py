import numpy as np
import pytest

from profiles import loading
from supervisor.core.capmodel import CapModel
from supervisor.demo.fleet import direct, fly
from supervisor.demo.metrics import Evaluator
from supervisor.demo.mission import ForceField
from supervisor.demo.quadrotor import Quadrotors
from supervisor.demo.scenario import People, Scenario


@pytest.fixture(scope="module")
def model() -> CapModel:
    regions = loading.load_body_regions()
    return CapModel(
        [loading.load_airframe("cognifly-carbon")], regions, loading.load_policy("default", regions)
    )


def test_quadrotor_acceleration_is_bounded_and_tracks() -> None:
    q = Quadrotors(np.zeros((1, 3)), max_accel_mps2=15.0, max_speed_mps=8.0)
    q.velocity_mps[:] = [8.0, 0.0, 0.0]
    q.step(np.zeros((1, 3)), 0.02)
    assert q.velocity_mps[0, 0] == pytest.approx(8.0 - 15.0 * 0.02)
    for _ in range(100):
        q.step(np.array([[20.0, 0.0, 0.0]]), 0.02)
    assert q.speeds_mps()[0] == pytest.approx(8.0)  # commands above v_max are clipped


def test_force_field_counts_crossings_and_swaps_goal() -> None:
    s = Scenario(n_drones=2)
    start = s.start_positions_m()
    ff = ForceField(s, start)
    at_goal = np.column_stack([ff.goal_x_m, start[:, 1], start[:, 2]])
    before = ff.goal_x_m.copy()
    ff.command_mps(at_goal, np.zeros((0, 3)))
    assert list(ff.crossings) == [1, 1] and list(ff.goal_x_m) == list(-before)


def test_people_stay_on_their_walk() -> None:
    s = Scenario()
    p = People(s)
    ys = np.array([p.positions_m(t)[:, 1] for t in np.linspace(0, 60, 600)])
    assert np.abs(ys).max() <= s.walk_half_span_m + 1e-9 and np.ptp(ys) > s.walk_half_span_m


def test_evaluator_impact_speed(model: CapModel) -> None:
    ev = Evaluator(model, 1, 8.0, 1.75)
    a, tq = 15.0, model.policy.response_latency_s
    v = 4.0
    d_stop = v * tq + v * v / (2 * a)
    person = np.array([[0.0, 0.0, 0.0]])
    ev.observe(0.0, 0.02, np.array([[d_stop + 0.05, 0.0, 1.3]]), np.array([[-v, 0, 0]]), person)
    assert ev.summary.contact_possible_s == 0.0  # it can stop in time
    ev.observe(0.02, 0.02, np.array([[0.1, 0.0, 1.3]]), np.array([[-v, 0, 0]]), person)
    assert ev.summary.worst_force_speed_mps == pytest.approx(v)  # too close to brake at all
    assert ev.summary.worst_ratio > 1.0 and ev.summary.reach_ratio > 1.0


def test_ungoverned_mission_flies_and_is_scored(model: CapModel) -> None:
    s = Scenario(n_drones=2)
    ev = Evaluator(model, 2, s.cruise_mps, s.person_height_m)
    mission = fly(s, 8.0, direct, ev, 15.0, 8.0, realtime=False)
    assert mission.crossings.sum() >= 1
    assert ev.summary.max_speed_mps == pytest.approx(8.0, abs=0.01)
    assert ev.summary.collab_time_s > 0.0


def test_reach_check_counts_a_drone_flying_at_a_person_not_one_passing(model: CapModel) -> None:
    """The demo's per-step reachability check: 6 m/s straight at a person 3 m away can touch
    them above the force cap; the same speed passing 4 m to the side cannot."""
    ev = Evaluator(model, 2, 8.0, 1.75)
    person = np.array([[0.0, 0.0, 0.0]])
    pos = np.array([[-3.0, 0.0, 1.3], [0.0, -4.0, 1.3]])
    vel = np.array([[6.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    ev.observe(0.0, 0.02, pos, vel, person)  # the force caps the check compares with
    ev.check_reach(pos, vel, vel, person)
    s = ev.summary
    assert s.reach_checked == 2 and s.reach_over == 1
    assert s.reach_excess_case[1] == 0  # type: ignore[index]  # the drone flying at them
    assert s.reach_worst_ratio > 1.0
