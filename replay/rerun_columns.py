"""The rerun view of a log, sent in bulk: one `send_columns` per entity and component.

`fleetsafe view` used to make one `rr.log` call per pose, detector frame and decision
(`RerunScene`, still what the live `RerunSink` uses): about 7 ms per pose. Here a pass over the
log collects each drone's and each source's samples as columns and sends them with
`rr.send_columns` on the `log_time` timeline: the same entities and components as the live
view (drones as points coloured by speed with trails, persons with their collaborative radius,
`plots/<id>/{speed_mps, cap_mps, output_mps, distance_m}`). Columns are sent whenever
`FLUSH_SAMPLES` samples are waiting, so memory stays bounded on long logs; a drone's trail
keeps its last `TRAIL_POINTS` positions across those sends.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import rerun as rr

from profiles.chart.scale import ramp_colour
from supervisor.core.capmodel import CapModel
from supervisor.core.inputs import Detections, Pose

TRAIL_POINTS = 300
TRAIL_EVERY = 5  # a trail row every this many poses
FLUSH_SAMPLES = 200_000
_CIRCLE = np.linspace(0.0, 2 * np.pi, 64)
_PERSON = (198, 40, 40)


def _lut(v_max: float, n: int = 256) -> npt.NDArray[np.uint8]:
    """Speed colours as an RGB table over [0, v_max] (the live view's ramp)."""
    out = np.full((n, 3), 150, dtype=np.uint8)
    for i in range(n):
        c = ramp_colour(v_max * i / (n - 1), v_max)
        if len(c) == 7:
            out[i] = (int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16))
    return out


def _time(t_ns: list[int]) -> rr.TimeColumn:
    return rr.TimeColumn("log_time", timestamp=np.asarray(t_ns, dtype="datetime64[ns]"))


@dataclass
class _Drone:
    t_ns: list[int] = field(default_factory=list)
    xyz: list[tuple[float, float, float]] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    d_t_ns: list[int] = field(default_factory=list)  # decisions
    cap: list[float] = field(default_factory=list)
    out: list[float] = field(default_factory=list)
    dist: list[float] = field(default_factory=list)
    trail_xyz: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    trail_speed: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    poses_sent: int = 0


@dataclass
class _Source:
    t_ns: list[int] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    xyz: list[tuple[float, float, float]] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)


class ColumnScene:
    def __init__(self, rec: rr.RecordingStream, model: CapModel | None, radius_m: float) -> None:
        self.rec = rec
        self.v_max = float(max(model.max_speed_mps)) if model is not None else 8.0
        self.radius_m = radius_m
        self._lut = _lut(self.v_max)
        self.drones: dict[str, _Drone] = defaultdict(_Drone)
        self.sources: dict[str, _Source] = defaultdict(_Source)
        self.waiting = 0

    # ------------------------------------------------------------------ collect

    def on_pose(self, t_ns: int, pose: Pose) -> None:
        d = self.drones[pose.drone_id]
        vx, vy, vz = pose.velocity_mps
        d.t_ns.append(t_ns)
        d.xyz.append(pose.position_m)
        d.speed.append((vx * vx + vy * vy + vz * vz) ** 0.5)
        self._count()

    def on_detections(self, t_ns: int, frame: Detections) -> None:
        s = self.sources[frame.source_id]
        s.t_ns.append(t_ns)
        s.counts.append(len(frame.persons))
        for p in frame.persons:
            x, y, _z = p.position_m
            s.xyz.append((x, y, (p.height_m or 1.75) / 2))
            s.labels.append(p.id)
        self._count()

    def on_decision(self, t_ns: int, drone_id: str, cap: float, out: float, dist: float) -> None:
        d = self.drones[drone_id]
        d.d_t_ns.append(t_ns)
        d.cap.append(cap)
        d.out.append(out)
        d.dist.append(dist)
        self._count()

    def _count(self) -> None:
        self.waiting += 1
        if self.waiting >= FLUSH_SAMPLES:
            self.flush()

    # ------------------------------------------------------------------ send

    def _colours(self, speed: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
        i = np.clip(np.rint(speed / self.v_max * (len(self._lut) - 1)), 0, len(self._lut) - 1)
        return self._lut[i.astype(np.int64)]

    def flush(self) -> None:
        for drone_id, d in self.drones.items():
            self._send_drone(drone_id, d)
        for source_id, s in self.sources.items():
            self._send_source(source_id, s)
        self.waiting = 0

    def _send(self, path: str, t_ns: list[int], columns: object) -> None:
        rr.send_columns(path, indexes=[_time(t_ns)], columns=columns, recording=self.rec)  # type: ignore[arg-type]

    def _send_drone(self, drone_id: str, d: _Drone) -> None:
        if d.t_ns:
            xyz = np.asarray(d.xyz, dtype=np.float64)
            speed = np.asarray(d.speed, dtype=np.float64)
            colours = self._colours(speed)
            n = len(d.t_ns)
            self._send(
                f"world/drones/{drone_id}",
                d.t_ns,
                rr.Points3D.columns(
                    positions=xyz, colors=colours, radii=np.full(n, 0.15), labels=[drone_id] * n
                ),
            )
            self._send(f"plots/{drone_id}/speed_mps", d.t_ns, rr.Scalars.columns(scalars=speed))
            self._send_trail(drone_id, d, xyz, speed)
            d.t_ns, d.xyz, d.speed = [], [], []
        if d.d_t_ns:
            self._send(f"plots/{drone_id}/cap_mps", d.d_t_ns, rr.Scalars.columns(scalars=d.cap))
            self._send(f"plots/{drone_id}/output_mps", d.d_t_ns, rr.Scalars.columns(scalars=d.out))
            dist = np.asarray(d.dist, dtype=np.float64)
            ok = np.isfinite(dist)
            if ok.any():
                t = np.asarray(d.d_t_ns, dtype=np.int64)[ok].tolist()
                self._send(f"plots/{drone_id}/distance_m", t, rr.Scalars.columns(scalars=dist[ok]))
            d.d_t_ns, d.cap, d.out, d.dist = [], [], [], []

    def _send_trail(
        self,
        drone_id: str,
        d: _Drone,
        xyz: npt.NDArray[np.float64],
        speed: npt.NDArray[np.float64],
    ) -> None:
        """A trail row at every TRAIL_EVERY-th pose (counted over the whole log): the drone's
        last TRAIL_POINTS positions, each coloured by its speed."""
        all_xyz = np.concatenate([d.trail_xyz, xyz])
        all_speed = np.concatenate([d.trail_speed, speed])
        base = d.poses_sent - len(d.trail_xyz)  # pose number of all_xyz[0]
        first = d.poses_sent + (-(d.poses_sent + 1)) % TRAIL_EVERY
        ends = np.arange(first, d.poses_sent + len(xyz), TRAIL_EVERY) - base  # indexes, inclusive
        ends = ends[ends >= 1]  # a trail needs two points
        if ends.size:
            starts = np.maximum(0, ends - (TRAIL_POINTS - 1))
            lengths = ends - starts + 1
            offsets = np.cumsum(lengths) - lengths
            idx = np.repeat(starts - offsets, lengths) + np.arange(int(lengths.sum()))
            t = np.asarray(d.t_ns, dtype=np.int64)[ends + base - d.poses_sent].tolist()
            cols = rr.Points3D.columns(
                positions=all_xyz[idx],
                colors=self._colours(all_speed[idx]),
                radii=np.full(idx.size, 0.03),
            ).partition(lengths)
            self._send(f"world/trails/{drone_id}", t, cols)
        d.poses_sent += len(xyz)
        d.trail_xyz = all_xyz[-(TRAIL_POINTS - 1) :]
        d.trail_speed = all_speed[-(TRAIL_POINTS - 1) :]

    def _send_source(self, source_id: str, s: _Source) -> None:
        if not s.t_ns:
            return
        counts = np.asarray(s.counts, dtype=np.int64)
        xyz = np.asarray(s.xyz, dtype=np.float64).reshape(-1, 3)
        n = len(xyz)
        self._send(
            f"world/persons/{source_id}",
            s.t_ns,
            rr.Points3D.columns(
                positions=xyz,
                colors=np.tile(np.array(_PERSON, dtype=np.uint8), (n, 1)),
                radii=np.full(n, 0.25),
                labels=s.labels,
            ).partition(counts),
        )
        circles = [
            np.column_stack(
                [x + self.radius_m * np.cos(_CIRCLE), y + self.radius_m * np.sin(_CIRCLE),
                 np.full(_CIRCLE.size, 0.01)]
            )
            for x, y, _z in xyz
        ]  # fmt: skip
        self._send(
            f"world/collaborative_radius/{source_id}",
            s.t_ns,
            rr.LineStrips3D.columns(
                strips=circles, colors=[_PERSON] * n, radii=np.full(n, 0.02)
            ).partition(counts),
        )
        s.t_ns, s.counts, s.xyz, s.labels = [], [], [], []
