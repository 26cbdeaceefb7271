"""Per-drone time series for the report's plots: speed, cap, output, distance, position."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

_NO_POSE = (math.nan, math.nan, math.nan)


@dataclass
class DroneSeries:
    t_ns: list[int] = field(default_factory=list)
    speed_mps: list[float] = field(default_factory=list)  # measured, latest pose
    cap_mps: list[float] = field(default_factory=list)
    output_mps: list[float] = field(default_factory=list)
    distance_m: list[float] = field(default_factory=list)  # to the nearest person, inf if none
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)


@dataclass
class Series:
    drones: dict[str, DroneSeries] = field(default_factory=dict)
    persons: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    zones: list[tuple[str, list[tuple[float, float]], float | None]] = field(default_factory=list)
    # drone -> (x_m, y_m, measured speed) of its latest pose, written by the auditor
    latest_pose: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    _det_count: int = 0

    def on_persons(self, persons: Any) -> None:
        self._det_count += 1
        if self._det_count % 5:
            return
        for p in persons:
            self.persons.setdefault(p.id, []).append((p.position_m[0], p.position_m[1]))

    def on_decision(self, d: Any, output_mps: float) -> None:
        self.on_row(d.drone_id, d.stamp_ns, d.cap_mps, output_mps, d.nearest_distance_m)

    def on_row(self, drone: str, t_ns: int, cap: float, output_mps: float, dist: float) -> None:
        s = self.drones.get(drone)
        if s is None:
            s = self.drones[drone] = DroneSeries()
        x, y, v = self.latest_pose.get(drone, _NO_POSE)
        s.t_ns.append(t_ns)
        s.speed_mps.append(v)
        s.cap_mps.append(cap)
        s.output_mps.append(output_mps)
        s.distance_m.append(dist)
        s.x_m.append(x)
        s.y_m.append(y)
