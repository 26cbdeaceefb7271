"""The stop latch: scopes, latching, releases of the same scope only, most restrictive wins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisor.core.geometry import points_in_polygon
from supervisor.stops.latch import (
    DRONE,
    FLEET,
    HOLD,
    LAND,
    LAND_SPEED_MPS,
    MAX_RELEASED,
    ZONE,
    Release,
    Scope,
    Stop,
    StopLatch,
    inside_polygon,
    land_velocity_mps,
)

SQUARE = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))
ZONE_A = Scope(ZONE, "bay-a", SQUARE, (0.0, 3.0))


def stop(sid: str, scope: Scope, action: str = HOLD, stamp: int = 100) -> Stop:
    return Stop(sid, scope, action, "test", "op1", stamp)


def release(scope: Scope, stamp: int = 200) -> Release:
    return Release(scope, "clear", "op1", stamp)


def test_scopes_cover_their_drones() -> None:
    assert Scope(FLEET).covers("d1", (9.0, 9.0, 9.0))
    assert Scope(DRONE, "d1").covers("d1", None)
    assert not Scope(DRONE, "d1").covers("d2", (1.0, 1.0, 1.0))
    assert ZONE_A.covers("d1", (1.0, 1.0, 1.0))
    assert not ZONE_A.covers("d1", (5.0, 1.0, 1.0))
    assert not ZONE_A.covers("d1", (1.0, 1.0, 3.5))  # above the zone's height band
    # an unknown position is inside every stopped zone
    assert ZONE_A.covers("d1", None)
    assert ZONE_A.covers("d1", (math.nan, 1.0, 1.0))


def test_bad_scopes_and_actions_are_refused() -> None:
    with pytest.raises(ValueError, match="scope kind"):
        Scope("room", "x")
    with pytest.raises(ValueError, match="target"):
        Scope(FLEET, "x")
    with pytest.raises(ValueError, match="target"):
        Scope(DRONE, "")
    with pytest.raises(ValueError, match="3 vertices"):
        Scope(ZONE, "z", ((0.0, 0.0), (1.0, 1.0)))
    with pytest.raises(ValueError, match="action"):
        Stop("s", Scope(FLEET), "pause", "", "op", 0)


def test_a_stop_is_latched_until_a_release_of_the_same_scope() -> None:
    latch = StopLatch()
    assert latch.apply(stop("s1", Scope(FLEET)))
    assert not latch.apply(stop("s1", Scope(FLEET)))  # the same stop twice: one
    assert latch.binding("d1", (1.0, 1.0, 1.0)) is not None
    # a release of another scope, or of a narrower one, releases nothing
    assert latch.release(release(ZONE_A)) == []
    assert latch.release(release(Scope(DRONE, "d1"))) == []
    assert latch.binding("d1", (1.0, 1.0, 1.0)) is not None
    # the same scope releases it
    assert [s.stop_id for s in latch.release(release(Scope(FLEET)))] == ["s1"]
    assert latch.binding("d1", (1.0, 1.0, 1.0)) is None


def test_a_release_does_not_release_a_wider_scope_either() -> None:
    latch = StopLatch()
    latch.apply(stop("drone", Scope(DRONE, "d1")))
    latch.apply(stop("zone", ZONE_A))
    latch.release(release(Scope(FLEET)))
    b = latch.binding("d1", (1.0, 1.0, 1.0))
    assert b is not None and {s.stop_id for s in b.stops} == {"drone", "zone"}
    latch.release(release(ZONE_A))
    b = latch.binding("d1", (1.0, 1.0, 1.0))
    assert b is not None and [s.stop_id for s in b.stops] == ["drone"]


def test_a_release_only_releases_stops_issued_before_it() -> None:
    latch = StopLatch()
    latch.apply(stop("old", Scope(FLEET), stamp=100))
    latch.apply(stop("new", Scope(FLEET), stamp=300))
    gone = latch.release(release(Scope(FLEET), stamp=200))
    assert [s.stop_id for s in gone] == ["old"]
    assert [s.stop_id for s in latch.active()] == ["new"]
    # the released stop, seen again (a replay, or read back from another holder), stays dead
    assert not latch.apply(stop("old", Scope(FLEET), stamp=100))
    assert [s.stop_id for s in latch.active()] == ["new"]


def test_a_new_stop_from_a_clock_behind_is_never_dropped() -> None:
    latch = StopLatch()
    latch.apply(stop("first", Scope(FLEET), stamp=100))
    latch.release(release(Scope(FLEET), stamp=500))  # a releasing operator's clock ahead
    assert latch.apply(stop("second", Scope(FLEET), stamp=300))  # issued later, stamped earlier
    assert [s.stop_id for s in latch.active()] == ["second"]


def test_the_most_restrictive_stop_wins() -> None:
    latch = StopLatch()
    latch.apply(stop("hold-fleet", Scope(FLEET), HOLD, stamp=100))
    latch.apply(stop("land-zone", ZONE_A, LAND, stamp=200))
    inside = latch.binding("d1", (1.0, 1.0, 1.0))
    outside = latch.binding("d2", (9.0, 1.0, 1.0))
    assert inside is not None and inside.action == LAND and inside.winner.stop_id == "land-zone"
    assert outside is not None and outside.action == HOLD
    assert outside.winner.stop_id == "hold-fleet"


def test_zone_membership_is_evaluated_at_each_call() -> None:
    latch = StopLatch()
    latch.apply(stop("z", ZONE_A))
    assert latch.binding("d1", (6.0, 2.0, 1.0)) is None  # outside: flies
    assert latch.binding("d1", (3.9, 2.0, 1.0)) is not None  # entered: holds


def test_land_descends_at_the_land_speed_to_the_floor() -> None:
    assert land_velocity_mps(1.0) == (0.0, 0.0, -LAND_SPEED_MPS)
    assert land_velocity_mps(None) == (0.0, 0.0, -LAND_SPEED_MPS)  # unknown: keep descending
    assert land_velocity_mps(0.01) == (0.0, 0.0, 0.0)


# Found by mutation testing (the tests below): the refusals' wording, a zone scope that only
# names its zone, a one-vertex polygon, a position's y read as its z, the even-odd rule's
# edges, a release stamped at the stop's own stamp, the memory of released ids and the order
# of `active()` all survived the tests above.


def test_refusals_name_the_allowed_kinds_and_actions() -> None:
    with pytest.raises(ValueError, match=r"^scope kind 'room': one of fleet, zone, drone$"):
        Scope("room", "x")
    with pytest.raises(ValueError, match=r"^stop action 'pause': one of hold, land$"):
        Stop("s", Scope(FLEET), "pause", "", "op", 0)


def test_a_zone_scope_needs_three_vertices_or_none() -> None:
    for few in (((0.0, 0.0),), ((0.0, 0.0), (1.0, 1.0))):
        with pytest.raises(ValueError, match="3 vertices"):
            Scope(ZONE, "z", few)
    named = Scope(ZONE, "bay-a")  # a release's scope: names the zone, covers every drone
    assert named.key == ZONE_A.key
    assert named.covers("d1", (50.0, -50.0, 9.0))


def test_a_zone_reads_the_position_as_x_y_z() -> None:
    tall = Scope(ZONE, "tall", SQUARE, (0.0, 10.0))
    assert tall.covers("d1", (1.0, 3.0, 5.0))  # y inside, z inside
    assert not tall.covers("d1", (1.0, 5.0, 3.0))  # y outside (z inside the square's y range)
    assert not tall.covers("d1", (5.0, 1.0, 3.0))  # x outside


# irregular polygons: no edge axis-aligned in the triangle, a concave "L" and a skewed quad
POLYGONS = (
    ((0.0, 0.0), (5.0, 1.0), (2.0, 4.0)),
    ((0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0)),
    ((1.0, -1.0), (6.0, 0.5), (5.0, 5.0), (-1.0, 3.0)),
)


@pytest.mark.parametrize("polygon", POLYGONS)
def test_the_latch_and_the_core_agree_on_who_is_inside_a_zone(polygon: tuple) -> None:
    """The shim's latch (pure Python) and the supervisor's core (numpy) must hold the same
    drones: a grid of points, its lines through every vertex and edge, boundary included."""
    xs = sorted({x for x, _ in polygon} | {i * 0.25 for i in range(-8, 30)})
    ys = sorted({y for _, y in polygon} | {i * 0.25 for i in range(-8, 24)})
    points = [(x, y) for x in xs for y in ys]
    core = points_in_polygon(np.array(points), np.array(polygon))
    latch = [inside_polygon(x, y, polygon) for x, y in points]
    assert latch == core.tolist()
    assert all(type(v) is bool for v in latch)
    assert 0 < sum(latch) < len(points)


def test_the_even_odd_rule_by_hand() -> None:
    tri = POLYGONS[0]
    assert inside_polygon(2.0, 1.5, tri) is True
    assert inside_polygon(4.9, 3.0, tri) is False  # right of the edge (5, 1)-(2, 4)
    assert inside_polygon(0.5, 1.5, tri) is False  # left of the edge (2, 4)-(0, 0)
    assert inside_polygon(2.5, 0.3, tri) is False  # below the edge (0, 0)-(5, 1)
    assert inside_polygon(2.5, 0.7, tri) is True


def test_a_release_stamped_with_the_stops_own_stamp_releases_it() -> None:
    latch = StopLatch()
    latch.apply(stop("s", Scope(FLEET), stamp=200))
    assert [s.stop_id for s in latch.release(release(Scope(FLEET), stamp=200))] == ["s"]


def test_the_newest_released_ids_are_remembered_the_oldest_forgotten() -> None:
    latch = StopLatch()
    for i in range(MAX_RELEASED + 1):
        latch.apply(stop(f"s{i}", Scope(DRONE, "d1"), stamp=i))
        latch.release(release(Scope(DRONE, "d1"), stamp=i))
    assert len(latch.released) == MAX_RELEASED
    assert not latch.apply(stop(f"s{MAX_RELEASED}", Scope(DRONE, "d1")))  # newest: still dead
    assert not latch.apply(stop("s1", Scope(DRONE, "d1")))  # oldest remembered one
    assert latch.apply(stop("s0", Scope(DRONE, "d1")))  # the one beyond memory latches again


def test_active_stops_are_listed_oldest_first_then_by_id() -> None:
    latch = StopLatch()
    for sid, stamp in (("c", 300), ("b", 100), ("z", 200), ("a", 100)):
        latch.apply(stop(sid, Scope(FLEET), stamp=stamp))
    assert [s.stop_id for s in latch.active()] == ["a", "b", "z", "c"]
