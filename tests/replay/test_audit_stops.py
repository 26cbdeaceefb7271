"""The audit's stop section on synthetic poses: in scope, obeyed, moved against."""

from __future__ import annotations

from replay.audit.stops import StopCompliance
from supervisor.stops.latch import FLEET, LAND, ZONE, Scope
from supervisor.stops.record import StopRecord

MS = 1_000_000
ZONE_A = Scope(ZONE, "a", ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)))


def record(scope: Scope, action: str = "hold", sid: str = "s1") -> StopRecord:
    return StopRecord("stop", sid, scope, action, "alice", "test", 1)


def compliance() -> StopCompliance:
    return StopCompliance({"d1": 200 * MS, "d2": 200 * MS}, 0.05, 0.3)


def test_time_to_full_obedience_and_a_drone_moving_against_the_stop() -> None:
    c = compliance()
    c.on_pose("d1", 0, (1.0, 1.0, 1.0), (1.0, 0.0, 0.0))
    c.on_pose("d2", 0, (9.0, 1.0, 1.0), (1.0, 0.0, 0.0))
    c.on_stop_event(10 * MS, record(Scope(FLEET)))
    c.on_pose("d1", 100 * MS, (1.1, 1.0, 1.0), (0.0, 0.0, 0.0))  # d1 holds
    c.on_pose("d2", 100 * MS, (9.1, 1.0, 1.0), (0.5, 0.0, 0.0))  # within its response time
    c.on_pose("d2", 300 * MS, (9.2, 1.0, 1.0), (0.5, 0.0, 0.0))  # past it: late
    r = c.result()
    (stop,) = r["stops"]
    assert stop["time_to_full_obedience_s"] is None and stop["late"] == ["d2"]
    assert r["moved_against_count"] == 0
    c.on_pose("d2", 400 * MS, (9.2, 1.0, 1.0), (0.0, 0.0, 0.0))
    assert c.result()["stops"][0]["time_to_full_obedience_s"] == 0.39
    c.on_pose("d1", 500 * MS, (1.2, 1.0, 1.0), (0.3, 0.0, 0.0))  # d1 had held: moves again
    against = {"stop_id": "s1", "drone_id": "d1", "poses": 1, "worst_speed_mps": 0.3,
               "first_ns": 500 * MS}  # fmt: skip
    assert c.result()["moved_against"] == [against]


def test_a_zone_stop_covers_drones_that_enter_and_a_land_stop_descends() -> None:
    c = compliance()
    c.on_pose("d1", 0, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    c.on_pose("d2", 0, (9.0, 1.0, 1.0), (-1.0, 0.0, 0.0))
    c.on_stop_event(0, record(ZONE_A, LAND))
    c.on_pose("d1", 50 * MS, (1.0, 1.0, 0.9), (0.0, 0.0, -0.3))  # landing: obeys
    c.on_pose("d2", 100 * MS, (5.0, 1.0, 1.0), (-1.0, 0.0, 0.0))  # outside: free
    c.on_pose("d2", 200 * MS, (3.5, 1.0, 1.0), (-1.0, 0.0, 0.0))  # entered
    c.on_pose("d2", 300 * MS, (3.4, 1.0, 1.0), (0.0, 0.0, 0.0))  # held
    c.on_pose("d2", 500 * MS, (3.0, 1.0, 1.0), (-1.0, 0.0, 0.0))  # moves again: against
    c.on_pose("d1", 600 * MS, (1.0, 1.0, 0.5), (0.0, 0.0, -0.5))  # landing too fast: against
    r = c.result()
    (stop,) = r["stops"]
    assert stop["drones_at_stop"] == ["d1"] and stop["drones_in_scope"] == ["d1", "d2"]
    assert stop["time_to_full_obedience_s"] == 0.05
    assert stop["obeyed_after_s"] == {"d1": 0.05, "d2": 0.1}
    assert [m["drone_id"] for m in r["moved_against"]] == ["d1", "d2"]


def test_a_release_ends_the_judgement_and_refusals_are_counted() -> None:
    c = compliance()
    c.on_pose("d1", 0, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    c.on_stop_event(0, record(Scope(FLEET)))
    c.on_stop_event(10 * MS, StopRecord("release", "", Scope(FLEET), "", "alice", "", 5, ("s1",)))
    c.on_stop_event(20 * MS, StopRecord("refused", "", None, "", "x", "", 0, refusal="bad_mac"))
    c.on_pose("d1", 900 * MS, (5.0, 1.0, 1.0), (2.0, 0.0, 0.0))
    r = c.result()
    assert r["moved_against_count"] == 0 and r["refused_messages"] == 1
    assert r["stops"][0]["released_ns"] == 10 * MS
