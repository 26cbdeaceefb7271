"""Per-drone time series for the report's plots, bounded whatever the log's length.

A drone's rows (time, measured speed, cap, output, distance to the nearest person, position)
are kept as they come until `BUFFER_ROWS` of them wait; they are then folded into an envelope
of at most `MAX_POINTS` time buckets. Each bucket keeps what a reader of the plots must not
lose: the lowest and the highest cap, output and measured speed in it, the closest approach
to a person and the measured speed then, and where the drone was when it flew fastest. A drone
with up to `MAX_POINTS` rows is plotted row by row; one with more is plotted folded, each
bucket's range drawn (`Plotted`), so the chart never has to thin a line by dropping points (a
spike between two kept points would vanish). Memory is then ~`BUFFER_ROWS` rows plus
`MAX_POINTS` buckets per drone, for an hour of log as for a minute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

BUFFER_ROWS = 4096  # a drone's rows kept as they came before they are folded
# A drone's envelope never holds more buckets: a folded line draws 2 points per bucket, within
# what a chart draws without thinning (profiles.chart.svg.MAX_POINTS), and ~900 px of width.
MAX_POINTS = 1000
FIRST_WIDTH_NS = 1_000_000  # the first bucket width: finer than any decision rate, doubled to fit

_NO_POSE = (math.nan, math.nan, math.nan)
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
# an envelope's columns, one entry per bucket
_COLS = (
    "t_first_ns",
    "t_last_ns",
    "cap_lo",
    "cap_hi",
    "out_lo",
    "out_hi",
    "speed_lo",
    "speed_hi",
    "dist_min",
    "speed_at_dist_min",
    "x_fastest",
    "y_fastest",
)


@dataclass(frozen=True)
class Plotted:
    """What the plots draw of one drone. Unfolded: every decision. Folded: each line passes
    through every bucket's lowest and highest value at its middle time, a distance point is a
    bucket's closest approach (coloured by the speed then), a trajectory point where the drone
    was fastest in its bucket."""

    width_ns: int  # the bucket width; 0 when every decision is drawn
    line_t_ns: list[int]
    cap_mps: list[float]
    output_mps: list[float]
    speed_mps: list[float]
    point_t_ns: list[int]
    distance_m: list[float]
    distance_speed_mps: list[float]
    x_m: list[float]
    y_m: list[float]
    xy_speed_mps: list[float]


def _group_starts(keys: I64) -> I64:
    """Indices where each run of equal (sorted) keys starts."""
    return np.concatenate(([0], np.flatnonzero(np.diff(keys)) + 1))


def _reduce(bucket: I64, env: dict[str, Any]) -> tuple[I64, dict[str, Any]]:
    """Rows (or buckets) with the same bucket index merged into one."""
    keys, inv = np.unique(bucket, return_inverse=True)
    k = len(keys)
    out: dict[str, Any] = {}
    first = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
    last = np.full(k, np.iinfo(np.int64).min, dtype=np.int64)
    np.minimum.at(first, inv, env["t_first_ns"])
    np.maximum.at(last, inv, env["t_last_ns"])
    out["t_first_ns"], out["t_last_ns"] = first, last
    for name in ("cap", "out", "speed"):
        lo, hi = np.full(k, np.nan), np.full(k, np.nan)
        np.fmin.at(lo, inv, env[f"{name}_lo"])  # NaN (no pose yet) only where all are NaN
        np.fmax.at(hi, inv, env[f"{name}_hi"])
        out[f"{name}_lo"], out[f"{name}_hi"] = lo, hi
    near = np.lexsort((env["dist_min"], inv))  # per bucket, the least distance first
    near = near[_group_starts(inv[near])]
    out["dist_min"] = env["dist_min"][near]
    out["speed_at_dist_min"] = env["speed_at_dist_min"][near]
    fast = np.lexsort((-env["speed_hi"], inv))  # per bucket, the highest speed first (NaN last)
    fast = fast[_group_starts(inv[fast])]
    out["x_fastest"], out["y_fastest"] = env["x_fastest"][fast], env["y_fastest"][fast]
    return keys, out


@dataclass
class DroneSeries:
    # rows not folded yet, in arrival order
    t_ns: list[int] = field(default_factory=list)
    speed_mps: list[float] = field(default_factory=list)  # measured, latest pose
    cap_mps: list[float] = field(default_factory=list)
    output_mps: list[float] = field(default_factory=list)
    distance_m: list[float] = field(default_factory=list)  # to the nearest person, inf if none
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    first_ns: int | None = None  # the time of the drone's first row
    rows: int = 0  # every row fed, folded or not
    width_ns: int = 0  # the envelope's bucket width; 0: nothing folded yet
    _bucket: I64 | None = None
    _env: dict[str, Any] | None = None

    def fold(self) -> None:
        """The rows waiting go into the envelope, which is then made to fit `MAX_POINTS`."""
        if not self.t_ns:
            return
        t = np.array(self.t_ns, dtype=np.int64)
        speed, cap, out = (
            np.array(v, dtype=np.float64) for v in (self.speed_mps, self.cap_mps, self.output_mps)
        )
        raw: dict[str, Any] = {
            "t_first_ns": t,
            "t_last_ns": t,
            "cap_lo": cap,
            "cap_hi": cap,
            "out_lo": out,
            "out_hi": out,
            "speed_lo": speed,
            "speed_hi": speed,
            "dist_min": np.array(self.distance_m, dtype=np.float64),
            "speed_at_dist_min": speed,
            "x_fastest": np.array(self.x_m, dtype=np.float64),
            "y_fastest": np.array(self.y_m, dtype=np.float64),
        }
        if self._env is None or self._bucket is None:
            self.width_ns = FIRST_WIDTH_NS
            env, bucket = raw, np.zeros(0, dtype=np.int64)
        else:
            env = {c: np.concatenate((self._env[c], raw[c])) for c in _COLS}
            bucket = self._bucket
        t0 = self.first_ns if self.first_ns is not None else int(t[0])
        bucket = np.concatenate((bucket, (t - t0) // self.width_ns))
        bucket, env = _reduce(bucket, env)
        while len(bucket) > MAX_POINTS:
            self.width_ns *= 2
            first: I64 = env["t_first_ns"]
            bucket, env = _reduce((first - t0) // self.width_ns, env)
        self._bucket, self._env = bucket, env
        for column in (self.t_ns, self.speed_mps, self.cap_mps, self.output_mps):
            column.clear()
        for column in (self.distance_m, self.x_m, self.y_m):
            column.clear()

    def closest_m(self) -> float:
        """The closest approach to a person over every row fed (inf: nobody seen)."""
        near = min(self.distance_m, default=math.inf)
        if self._env is not None and len(self._env["dist_min"]):
            near = min(near, float(np.min(self._env["dist_min"])))
        return near

    def plotted(self) -> Plotted:
        if self._env is None and len(self.t_ns) <= MAX_POINTS:  # every decision, as it is
            return Plotted(
                0,
                list(self.t_ns),
                list(self.cap_mps),
                list(self.output_mps),
                list(self.speed_mps),
                list(self.t_ns),
                list(self.distance_m),
                list(self.speed_mps),
                list(self.x_m),
                list(self.y_m),
                list(self.speed_mps),
            )
        self.fold()
        e = self._env
        assert e is not None
        mid = (e["t_first_ns"] + (e["t_last_ns"] - e["t_first_ns"]) // 2).tolist()

        def both(name: str) -> list[float]:
            return np.column_stack((e[f"{name}_lo"], e[f"{name}_hi"])).ravel().tolist()

        return Plotted(
            self.width_ns,
            [t for t in mid for _ in (0, 1)],
            both("cap"),
            both("out"),
            both("speed"),
            mid,
            e["dist_min"].tolist(),
            e["speed_at_dist_min"].tolist(),
            e["x_fastest"].tolist(),
            e["y_fastest"].tolist(),
            e["speed_hi"].tolist(),
        )


@dataclass
class Series:
    drones: dict[str, DroneSeries] = field(default_factory=dict)
    # person -> [sum of x_m, sum of y_m, samples]: every 5th frame, for the mean position
    persons: dict[str, list[float]] = field(default_factory=dict)
    zones: list[tuple[str, list[tuple[float, float]], float | None]] = field(default_factory=list)
    # drone -> (x_m, y_m, measured speed) of its latest pose, written by the auditor
    latest_pose: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    _det_count: int = 0

    def on_persons(self, persons: Any) -> None:
        self._det_count += 1
        if self._det_count % 5:
            return
        for p in persons:
            acc = self.persons.get(p.id)
            if acc is None:
                acc = self.persons[p.id] = [0.0, 0.0, 0]
            acc[0] += p.position_m[0]
            acc[1] += p.position_m[1]
            acc[2] += 1

    def person_means(self) -> dict[str, tuple[float, float]]:
        return {pid: (sx / n, sy / n) for pid, (sx, sy, n) in self.persons.items() if n}

    def on_row(self, drone: str, t_ns: int, cap: float, output_mps: float, dist: float) -> None:
        s = self.drones.get(drone)
        if s is None:
            s = self.drones[drone] = DroneSeries(first_ns=t_ns)
        x, y, v = self.latest_pose.get(drone, _NO_POSE)
        s.t_ns.append(t_ns)
        s.speed_mps.append(v)
        s.cap_mps.append(cap)
        s.output_mps.append(output_mps)
        s.distance_m.append(dist)
        s.x_m.append(x)
        s.y_m.append(y)
        s.rows += 1
        if len(s.t_ns) >= BUFFER_ROWS:
            s.fold()
