"""Stops over the core's decisions: binding = stop, naming the stop, on both core paths."""

from __future__ import annotations

import numpy as np

from supervisor.core.engine import decide_vectorized
from supervisor.core.reasons import Binding
from supervisor.core.stopped import apply_stops
from supervisor.stops.latch import (
    DRONE,
    FLEET,
    HOLD,
    LAND,
    LAND_SPEED_MPS,
    TOUCHDOWN_M,
    ZONE,
    Scope,
    Stop,
    land_velocity_mps,
)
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


# Found by mutation testing (the tests below): a drone-scope stop covering nothing, a one-drone
# batch passing unstopped, one unknown position putting the whole fleet in every stopped zone,
# the height band's edges, a second land stop overwriting the first, and touchdown's edge
# all survived the tests above.


def test_a_drone_stop_holds_that_drone_only() -> None:
    s = scene()
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("d", Scope(DRONE, "d2"))])
    assert [b == Binding.STOP for b in out.binding.tolist()] == [False, False, True, False]
    assert out.cap_mps[2] == 0.0 and not out.limited_velocity_mps[2].any()
    assert out.stop_of(2) == "d (hold drone d2, by alice)"
    assert out.limited_yaw_rate_rps.tolist() == [0.3, 0.3, 0.0, 0.3]  # the others keep their yaw
    assert [out.stop_of(i) for i in (0, 1, 3)] == [None, None, None]


def test_a_batch_of_one_drone_is_stopped_too() -> None:
    """The service decides one command at a time: a batch of one row must not pass a stop."""
    s = Scene(model(), 1)
    s.persons([(20.0, 20.0, 0.0)])
    s.pose(0, (1.0, 1.0, 1.0))
    s.command(0, (1.0, 0.0, 0.0))
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("f", Scope(FLEET))])
    assert out.binding.tolist() == [Binding.STOP]
    assert out.limited_velocity_mps.tolist() == [[0.0, 0.0, 0.0]]


def test_an_unknown_position_puts_only_that_drone_in_every_stopped_zone() -> None:
    s = scene()
    position = s.fleet.position_m.copy()
    position[2] = np.nan  # d2's position unknown; d3 is known and outside bay-a
    out = apply_stops(s.decide(), position, [stop("z", ZONE_A)])
    assert out.binding.tolist() == [Binding.STOP, Binding.STOP, Binding.STOP, Binding.PLATFORM]


def test_a_zone_stop_covers_its_height_band_edges_as_the_latch_does() -> None:
    band = Scope(ZONE, "bay-a", ZONE_A.polygon, (1.0, 1.5))
    s = scene()
    s.pose(2, (3.0, 3.0, 1.6))  # inside the polygon, above the band
    s.pose(3, (3.0, 1.0, 0.99))  # inside the polygon, below the band
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("z", band)])
    held = [b == Binding.STOP for b in out.binding.tolist()]
    assert held == [True, True, False, False]  # z = 1.0 and z = 1.5: the band's edges
    assert held == [band.covers(f"d{i}", s.fleet.position_m[i].tolist()) for i in range(4)]


def test_two_land_stops_each_land_their_own_drone() -> None:
    s = scene()
    stops = [stop("l0", Scope(DRONE, "d0"), LAND, 1), stop("l2", Scope(DRONE, "d2"), LAND, 2)]
    out = apply_stops(s.decide(), s.fleet.position_m, stops)
    assert out.binding.tolist() == [
        Binding.STOP_LAND,
        Binding.PLATFORM,
        Binding.STOP_LAND,
        Binding.PLATFORM,
    ]
    for i in (0, 2):
        assert out.limited_velocity_mps[i].tolist() == [0.0, 0.0, -LAND_SPEED_MPS]
        assert out.cap_mps[i] == LAND_SPEED_MPS


def test_a_landing_drone_at_touchdown_height_holds_as_the_shim_does() -> None:
    s = scene()
    s.pose(3, (9.0, 9.0, TOUCHDOWN_M))
    s.pose(2, (8.0, 1.0, TOUCHDOWN_M + 0.01))
    out = apply_stops(s.decide(), s.fleet.position_m, [stop("l", Scope(FLEET), LAND)])
    assert out.limited_velocity_mps[3].tolist() == list(land_velocity_mps(TOUCHDOWN_M))
    assert out.limited_velocity_mps[3].tolist() == [0.0, 0.0, 0.0]
    assert out.limited_velocity_mps[2].tolist() == [0.0, 0.0, -LAND_SPEED_MPS]
