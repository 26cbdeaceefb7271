"""The audit's operator stops: each stop, its scope, the time until every drone in scope
obeyed, and any drone that moved against it.

Judged from the drones' own poses, not from the supervisor's decisions: a drone is in a stop's
scope when the scope covers it (`Scope.covers` on its latest logged position; a zone stop covers
a drone once it is inside), and it obeys when its measured speed is within `tolerance_mps` of
still (hold) or of a straight descent at no more than the land speed (land). A drone that had
obeyed and is then measured moving beyond that while still in scope moved against the stop (a
FAIL). A drone slower to obey than its response time (policy latency + v_max / a_max, counted
from the first logged decision the stop bound it, or from entering the scope when none names
it) is listed as late (a WARN: the drone's own braking, or a latency above the policy's).
Time to full obedience: from the stop's record in the log
to the first pose at which every drone covered at the stop had obeyed (None while any has not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from supervisor.stops.latch import LAND
from supervisor.stops.record import StopRecord

MAX_VIOLATIONS_LISTED = 20


@dataclass
class _Drone:
    in_scope_ns: int  # since when it is in scope (the stop's time, or when it entered)
    bound_ns: int | None = None  # the first logged decision bound by the stop, since then
    obeyed_ns: int | None = None
    against: int = 0  # poses moving after having obeyed
    worst_mps: float = 0.0
    first_against_ns: int | None = None
    late: bool = False  # not obeyed within its response time


@dataclass
class _Episode:
    record: StopRecord
    start_ns: int
    at_stop: set[str]  # drones covered when the stop was recorded
    drones: dict[str, _Drone] = field(default_factory=dict)
    released_ns: int | None = None
    full_ns: int | None = None  # every drone of `at_stop` obeyed


@dataclass
class StopCompliance:
    response_ns: dict[str, int]  # per drone, as the state compliance's
    tolerance_mps: float
    land_speed_mps: float
    episodes: list[_Episode] = field(default_factory=list)
    positions: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    refused: int = 0

    def on_stop_event(self, recv_ns: int, r: StopRecord) -> None:
        if r.event == "refused":
            self.refused += 1
        elif r.event == "stop" and r.scope is not None:
            ep = _Episode(r, recv_ns, set())
            for d in self.response_ns:  # the drones heard from; the others join on their pose
                if d in self.positions and r.scope.covers(d, self.positions[d]):
                    ep.at_stop.add(d)
                    ep.drones[d] = _Drone(recv_ns)
            if not ep.at_stop:  # nobody in scope: obeyed at once
                ep.full_ns = recv_ns
            self.episodes.append(ep)
        elif r.event == "release":
            for ep in self.episodes:
                if ep.released_ns is None and ep.record.stop_id in r.released:
                    ep.released_ns = recv_ns

    def on_pose(self, drone: str, recv_ns: int, position_m: Any, velocity_mps: Any) -> None:
        self.positions[drone] = (position_m[0], position_m[1], position_m[2])
        for ep in self.episodes:
            if ep.released_ns is not None:
                continue
            self._judge(ep, drone, recv_ns, velocity_mps)

    def on_decision(self, drone: str, t_ns: int, binding: str) -> None:
        """A logged decision: the first one bound by a stop starts the drone's response time."""
        if binding not in ("stop", "stop_land"):
            return
        for ep in self.episodes:
            d = ep.drones.get(drone)
            if ep.released_ns is None and d is not None and d.bound_ns is None:
                d.bound_ns = t_ns

    def _judge(self, ep: _Episode, drone: str, t_ns: int, v: Any) -> None:
        scope = ep.record.scope
        assert scope is not None
        d = ep.drones.get(drone)
        if not scope.covers(drone, self.positions[drone]):
            return  # outside (a zone drone that left before the stop held it, or never came)
        if d is None:
            d = ep.drones[drone] = _Drone(t_ns)
        if self._obeys(ep.record.action, v):
            if d.obeyed_ns is None:
                d.obeyed_ns = t_ns
                if ep.full_ns is None and all(
                    ep.drones[x].obeyed_ns is not None for x in ep.at_stop
                ):
                    ep.full_ns = t_ns
            return
        if d.obeyed_ns is None:
            since = d.in_scope_ns if d.bound_ns is None else d.bound_ns
            d.late |= t_ns - since > self.response_ns.get(drone, 0)
            return
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        d.against += 1
        d.worst_mps = max(d.worst_mps, speed)
        if d.first_against_ns is None:
            d.first_against_ns = t_ns

    def _obeys(self, action: str, v: Any) -> bool:
        tol = self.tolerance_mps
        if action == LAND:
            horizontal = math.hypot(v[0], v[1])
            return horizontal <= tol and -(self.land_speed_mps + tol) <= v[2] <= tol
        return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) <= tol

    def result(self) -> dict[str, Any]:
        stops = []
        against = []
        for ep in self.episodes:
            r = ep.record
            assert r.scope is not None
            for drone, d in sorted(ep.drones.items()):
                if d.against:
                    against.append({
                        "stop_id": r.stop_id, "drone_id": drone, "poses": d.against,
                        "worst_speed_mps": d.worst_mps, "first_ns": d.first_against_ns,
                    })  # fmt: skip
            stops.append({
                "stop_id": r.stop_id,
                "scope": r.scope.label,
                "action": r.action,
                "operator_id": r.operator_id,
                "reason": r.reason,
                "start_ns": ep.start_ns,
                "released_ns": ep.released_ns,
                "drones_at_stop": sorted(ep.at_stop),
                "drones_in_scope": sorted(ep.drones),
                "time_to_full_obedience_s": None
                if ep.full_ns is None
                else (ep.full_ns - ep.start_ns) / 1e9,
                "late": sorted(x for x, d in ep.drones.items() if d.late),
                "obeyed_after_s": {
                    x: None if d.obeyed_ns is None else (d.obeyed_ns - d.in_scope_ns) / 1e9
                    for x, d in sorted(ep.drones.items())
                },
            })  # fmt: skip
        return {
            "count": len(stops),
            "stops": stops,
            "moved_against": against[:MAX_VIOLATIONS_LISTED],
            "moved_against_count": len(against),
            "refused_messages": self.refused,
            "tolerance_mps": self.tolerance_mps,
        }
