"""Stops over the core's decisions: binding = stop, naming the stop, on both core paths."""

from __future__ import annotations

import numpy as np

from supervisor.core.engine import decide_vectorized
from supervisor.core.reasons import Binding
from supervisor.core.stopped import apply_stops
from supervisor.stops.latch import DRONE, FLEET, HOLD, LAND, LAND_SPEED_MPS, ZONE, Scope, Stop
from tests.core.fleet_builders import NOW_NS, Scene, model

ZONE_A = Scope(ZONE, "bay-a", ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)))


def scene() -> Scene:
    s = Scene(model(), 4)
    s.persons([(20.0, 20.0, 0.0)])
    for i, pos in enumerate([(1.0, 1.0, 1.0), (2.0, 3.0, 1.5), (8.0, 1.0, 1.0), (9.0, 9.0, 0.02)]):
        s.pose(i, pos)
        s.command(i, (1.0, 0.5, 0.2), yaw=0.3)
    return s


def stop(sid: str, scope: Scope, action: str = HOLD, stamp: int = 1) -> Stop:
    return Stop(sid, scope, action, "test", "alice", stamp)


def test_no_stop_leaves_the_batch_alone() -> None:
    s = scene()
    batch = s.decide()
    assert apply_stops(batch, s.fleet.position_m, []) is batch
    other = [stop("d9", Scope(DRONE, "d9"))]
    assert apply_stops(batch, s.fleet.position_m, other) is batch


def test_a_zone_stop_holds_only_the_drones_inside() -> None:
    s = scene()
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("z1", ZONE_A)])
    assert out.binding.tolist()[:2] == [Binding.STOP, Binding.STOP]
    assert Binding.STOP not in out.binding.tolist()[2:]
    assert out.cap_mps[0] == 0.0 and not out.limited_velocity_mps[:2].any()
    assert out.limited_yaw_rate_rps[0] == 0.0 and out.limited_velocity_mps[2].any()
    row = out.row(0)
    assert row.binding == "stop" and row.reason == "stop z1 (hold zone bay-a, by alice): hold"


def test_land_beats_hold_and_descends_until_the_floor() -> None:
    s = scene()
    stops = [stop("f", Scope(FLEET), HOLD, 1), stop("z", ZONE_A, LAND, 2)]
    out = apply_stops(s.decide(), s.fleet.position_m, stops)
    assert out.binding.tolist() == [Binding.STOP_LAND] * 2 + [Binding.STOP] * 2
    assert out.limited_velocity_mps[0].tolist() == [0.0, 0.0, -LAND_SPEED_MPS]
    assert out.cap_mps[0] == LAND_SPEED_MPS
    assert "z (land zone bay-a" in out.reason(1) and "f (hold fleet" in out.reason(2)
    # a landing drone at the floor holds
    land_all = apply_stops(s.decide(), s.fleet.position_m, [stop("l", Scope(FLEET), LAND)])
    assert land_all.limited_velocity_mps[3].tolist() == [0.0, 0.0, 0.0]


def test_a_drone_with_a_stale_pose_is_inside_every_stopped_zone() -> None:
    s = scene()
    s.pose(2, (8.0, 1.0, 1.0), stamp_ns=NOW_NS - 10**9)  # stale: where is it?
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("z", ZONE_A)])
    assert out.binding[2] == Binding.STOP and out.binding[3] != Binding.STOP


def test_both_core_paths_give_the_same_stopped_batch() -> None:
    s = scene()
    stops = [stop("z", ZONE_A, LAND), stop("d", Scope(DRONE, "d3"))]
    fast = apply_stops(s.decide(), s.fleet.position_m, stops)
    ref = apply_stops(
        decide_vectorized(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts),
        s.fleet.position_m,
        stops,
    )
    for name in ("binding", "cap_mps", "limited_velocity_mps", "limited_yaw_rate_rps"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name))
    assert fast.stop_index is not None and ref.stop_index is not None
    np.testing.assert_array_equal(fast.stop_index, ref.stop_index)
    assert fast.stop_labels == ref.stop_labels
    assert [fast.reason(i) for i in range(4)] == [ref.reason(i) for i in range(4)]
