"""The simulated world of a generated scenario: people walking, detectors seeing them (with
their rate, latency, noise, coverage and faults), and the drones' waypoint missions.

Everything here is deterministic: people follow their paths in time, detector noise comes
from `numpy.random.default_rng([seed, source])`, and a mission's command depends only on the
drone's position and its progress along the route.
"""

from __future__ import annotations

import bisect

import numpy as np
import numpy.typing as npt

from replay.scenarios.model import PersonSpec, Scenario, SourceSpec
from supervisor.core.geometry import points_in_polygon
from supervisor.core.inputs import Detections, Person

F64 = npt.NDArray[np.float64]
SEC = 1_000_000_000
ARRIVE_M = 0.25  # a waypoint within this is reached


def _ns(s: float) -> int:
    return round(s * SEC)


class Walker:
    """A person walking a polyline back and forth (stationary on a one-point path)."""

    def __init__(self, spec: PersonSpec) -> None:
        self.spec = spec
        self.points = np.array(spec.path_m, dtype=np.float64)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        self._cum = self.cum.tolist()  # as floats, for `xy`
        self._points = self.points.tolist()

    def present(self, t_s: float) -> bool:
        s = self.spec
        return t_s >= s.appear_s and (s.leave_s is None or t_s < s.leave_s)

    def xy(self, t_s: float) -> tuple[float, float]:
        if self.length <= 0.0:
            return float(self.points[0, 0]), float(self.points[0, 1])
        d = (self.spec.speed_mps * max(0.0, t_s - self.spec.appear_s)) % (2 * self.length)
        d = d if d <= self.length else 2 * self.length - d
        cum = self._cum
        k = min(max(bisect.bisect_right(cum, d) - 1, 0), len(cum) - 2)
        span = cum[k + 1] - cum[k]
        f = 0.0 if span <= 0 else (d - cum[k]) / span
        (x0, y0), (x1, y1) = self._points[k], self._points[k + 1]
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0)


def detector_frames(
    spec: SourceSpec, walkers: list[Walker], duration_s: float, start_ns: int, seed: int
) -> list[tuple[int, Detections]]:
    """(arrival ns, frame) of a source over the run, by arrival: what it saw at each capture,
    with its noise, coverage and faults."""
    rng = np.random.default_rng([seed, sum(spec.id.encode())])
    cov = None if spec.coverage_xy_m is None else np.array(spec.coverage_xy_m)
    out: list[tuple[int, Detections]] = []
    last: Detections | None = None
    n = int(np.floor(duration_s * spec.rate_hz)) + 1
    for j in range(n):
        t_s = j / spec.rate_hz
        faults = [f for f in spec.faults if f.start_s <= t_s < f.end_s]
        noise = rng.normal(0.0, 1.0, (len(walkers), 2)) * spec.position_sigma_m
        if any(f.kind == "dropout" for f in faults):
            continue
        delay_s = sum(f.delay_s for f in faults if f.kind == "delay")
        arrival = start_ns + _ns(t_s + spec.latency_s + delay_s)
        if any(f.kind == "freeze" for f in faults):
            if last is not None:
                out.append((arrival, last))  # re-sent unchanged: its stamp ages
            continue
        people = []
        for w, (dx, dy) in zip(walkers, noise, strict=True):
            if not w.present(t_s):
                continue
            x, y = w.xy(t_s)
            if cov is not None and not points_in_polygon(np.array([[x, y]]), cov)[0]:
                continue
            h = w.spec.height_m if w.spec.height_reported else None
            people.append(
                Person(
                    w.spec.id, (float(x + dx), float(y + dy), 0.0), None, h, spec.position_sigma_m
                )
            )
        last = Detections(spec.id, start_ns + _ns(t_s), tuple(people))
        out.append((arrival, last))
    out.sort(key=lambda e: e[0])
    return out


class Missions:
    """Every drone's waypoints, flown in order and back (or held at the last)."""

    def __init__(self, sc: Scenario) -> None:
        routes, loop, cruise = [], [], []
        for d in sc.drones:
            for k in range(d.count):
                off = np.array(d.spacing_m) * k
                start = np.array(d.start_m) + off
                routes.append([start, *(np.array(w) + off for w in d.waypoints_m)])
                loop.append(d.loop)
                cruise.append(d.cruise_mps)
        n = len(routes)
        self.length = np.array([len(r) for r in routes], dtype=np.int64)
        self.points = np.zeros((n, int(self.length.max()), 3))
        for i, r in enumerate(routes):
            self.points[i, : len(r)] = r
        self.start_m = self.points[:, 0].copy()
        self.loop = np.array(loop, dtype=bool)
        self.cruise_mps = np.array(cruise)[:, None]
        self.target = np.minimum(1, self.length - 1)  # index into the route; 0 is the start
        self.step = np.ones(n, dtype=np.int64)
        self._rows = np.arange(n)
        self._routed = self.length > 1  # a route beyond its start

    def commands(self, pos: F64) -> F64:
        goal = self.points[self._rows, self.target]
        to = goal - pos  # its length as np.linalg.norm(to, axis=1) computes it, but cheaper
        arrived = (np.sqrt(np.add.reduce(to * to, axis=1)) < ARRIVE_M) & self._routed
        if arrived.any():
            for i in arrived.nonzero()[0].tolist():  # the next waypoint, or turn round, or hold
                nxt = self.target[i] + self.step[i]
                if 0 <= nxt < self.length[i]:
                    self.target[i] = nxt
                elif self.loop[i]:
                    self.step[i] = -self.step[i]
                    self.target[i] += self.step[i]
                goal[i] = self.points[i, self.target[i]]
            to = goal - pos
        dist = np.sqrt(np.einsum("ij,ij->i", to, to))[:, None]
        speed = np.minimum(self.cruise_mps, 1.5 * dist)
        return np.where(dist > 1e-9, to / np.maximum(dist, 1e-9) * speed, 0.0)
