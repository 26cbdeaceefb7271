"""The rerun view of a fleet: the hall, drones with trails coloured by speed, persons with
their collaborative radius, and per-drone time series of speed, cap and distance.

Fed by `fleetsafe view` (from a log) and by `RerunSink` (live); both log in supervisor time on
the `log_time` timeline.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import rerun as rr

from profiles.chart.scale import ramp_colour as speed_colour
from supervisor.core.capmodel import CapModel
from supervisor.core.inputs import Detections, Pose
from supervisor.core.separation import separation_distance_m

TRAIL_POINTS = 300
TRAIL_EVERY = 5  # re-log a trail every this many poses


def _rgb(v: float, v_max: float) -> tuple[int, int, int]:
    c = speed_colour(v, v_max)
    return (int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16)) if len(c) == 7 else (150,) * 3


def _circle(x: float, y: float, r: float, n: int = 64) -> list[tuple[float, float, float]]:
    a = np.linspace(0.0, 2 * math.pi, n)
    return [(x + r * math.cos(t), y + r * math.sin(t), 0.01) for t in a]


class RerunScene:
    def __init__(self, rec: rr.RecordingStream, model: CapModel | None) -> None:
        self.rec = rec
        self.v_max = float(max(model.max_speed_mps)) if model is not None else 8.0
        self.radius_m = 0.0
        self._trails: dict[str, deque[tuple[tuple[float, float, float], float]]] = {}
        self._n: dict[str, int] = {}
        if model is not None:
            p = model.policy
            self.radius_m = float(
                separation_distance_m(
                    self.v_max,
                    p.response_latency_s,
                    float(min(model.max_decel_mps2)),
                    p.margin_m,
                    p.human_speed_mps,
                )
            )
            strips = [
                [(x, y, 0.0) for x, y in (*z.polygon_xy_m, z.polygon_xy_m[0])] for z in p.zones
            ]
            if strips:
                rr.log(
                    "world/zones",
                    rr.LineStrips3D(strips, colors=(141, 110, 99), labels=[z.id for z in p.zones]),
                    static=True,
                    recording=rec,
                )

    def _time(self, t_ns: int) -> None:
        rr.set_time("log_time", timestamp=np.datetime64(int(t_ns), "ns"), recording=self.rec)

    def on_pose(self, t_ns: int, pose: Pose) -> None:
        self._time(t_ns)
        v = math.sqrt(sum(c * c for c in pose.velocity_mps))
        d = pose.drone_id
        colour = _rgb(v, self.v_max)
        rr.log(
            f"world/drones/{d}",
            rr.Points3D([pose.position_m], colors=[colour], radii=0.15, labels=[d]),
            recording=self.rec,
        )
        trail = self._trails.setdefault(d, deque(maxlen=TRAIL_POINTS))
        trail.append((pose.position_m, v))
        self._n[d] = self._n.get(d, 0) + 1
        if self._n[d] % TRAIL_EVERY == 0 and len(trail) > 1:
            pts = [p for p, _ in trail]
            segs = [[pts[i], pts[i + 1]] for i in range(len(pts) - 1)]
            cols = [_rgb(s, self.v_max) for _, s in list(trail)[1:]]
            rr.log(
                f"world/trails/{d}",
                rr.LineStrips3D(segs, colors=cols, radii=0.03),
                recording=self.rec,
            )
        rr.log(f"plots/{d}/speed_mps", rr.Scalars(v), recording=self.rec)

    def on_detections(self, t_ns: int, frame: Detections) -> None:
        self._time(t_ns)
        pos = [p.position_m for p in frame.persons]
        rr.log(
            f"world/persons/{frame.source_id}",
            rr.Points3D(
                [
                    (x, y, (h or 1.75) / 2)
                    for (x, y, _z), h in zip(pos, [p.height_m for p in frame.persons], strict=True)
                ],
                colors=(198, 40, 40),
                radii=0.25,
                labels=[p.id for p in frame.persons],
            ),
            recording=self.rec,
        )
        rr.log(
            f"world/collaborative_radius/{frame.source_id}",
            rr.LineStrips3D(
                [_circle(x, y, self.radius_m) for x, y, _z in pos], colors=(198, 40, 40), radii=0.02
            ),
            recording=self.rec,
        )

    def on_decision(
        self, t_ns: int, drone_id: str, cap_mps: float, output_mps: float, distance_m: float
    ) -> None:
        self._time(t_ns)
        rr.log(f"plots/{drone_id}/cap_mps", rr.Scalars(cap_mps), recording=self.rec)
        rr.log(f"plots/{drone_id}/output_mps", rr.Scalars(output_mps), recording=self.rec)
        if math.isfinite(distance_m):
            rr.log(f"plots/{drone_id}/distance_m", rr.Scalars(distance_m), recording=self.rec)
