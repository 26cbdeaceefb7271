"""The audit report's figures, as inline SVG.

Speed against cap over time per drone; distance to the nearest person coloured by speed (the
paper's validation figure, bottom); trajectories coloured by speed with each person's
collaborative-space radius S(v_max) and the policy zones (the figure's top).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from replay.audit.series import DroneSeries
from replay.audit.svg import Plot, speed_colour, stride

if TYPE_CHECKING:
    from replay.audit.run import AuditResult


def speed_plot(d: str, s: DroneSeries, t0: int, v_max: float) -> str:
    k = stride(len(s.t_ns))
    t = [(x - t0) / 1e9 for x in s.t_ns[::k]]
    top = max([v_max, *(c for c in s.cap_mps if math.isfinite(c))]) * 1.05
    p = Plot(
        (t[0] if t else 0.0, t[-1] if t else 1.0),
        (0.0, top),
        x_label="log time (s)",
        y_label="speed (m/s)",
        title=f"drone {d}",
        height=220,
    )
    p.line(t, s.cap_mps[::k], "#c62828", 1.6, label="cap")
    p.line(t, s.output_mps[::k], "#1565c0", 1.2, label="output command")
    p.line(t, s.speed_mps[::k], "#2e7d32", 1.2, "4 2", label="measured speed")
    p.legend([("cap", "#c62828"), ("output command", "#1565c0"), ("measured", "#2e7d32")])
    return p.svg()


def distance_plot(d: str, s: DroneSeries, t0: int, v_max: float, radius_m: float) -> str:
    k = stride(len(s.t_ns))
    t = [(x - t0) / 1e9 for x in s.t_ns[::k]]
    dist = s.distance_m[::k]
    finite = [x for x in dist if math.isfinite(x)]
    top = max([radius_m * 1.3, *finite]) if finite else radius_m * 1.3
    p = Plot(
        (t[0] if t else 0.0, t[-1] if t else 1.0),
        (0.0, top),
        x_label="log time (s)",
        y_label="distance to nearest person (m)",
        title=f"drone {d}",
        height=220,
    )
    p.line(
        [t[0], t[-1]] if t else [],
        [radius_m, radius_m] if t else [],
        "#888",
        1.0,
        "6 3",
        label="collaborative radius S(v_max)",
    )
    p.points(t, dist, [speed_colour(v, v_max) for v in s.speed_mps[::k]])
    p.text(t[0] if t else 0.0, radius_m, f"S(v_max) = {radius_m:.1f} m", "#666")
    p.colourbar(v_max, "m/s")
    return p.svg()


def trajectory_plot(result: AuditResult, v_max: float, radius_m: float) -> str:
    xs: list[float] = []
    ys: list[float] = []
    for s in result.series.drones.values():
        xs += [x for x in s.x_m if math.isfinite(x)]
        ys += [y for y in s.y_m if math.isfinite(y)]
    persons = {
        pid: (sum(x for x, _ in pts) / len(pts), sum(y for _, y in pts) / len(pts))
        for pid, pts in result.series.persons.items()
        if pts
    }
    for x, y in persons.values():
        xs += [x - radius_m, x + radius_m]
        ys += [y - radius_m, y + radius_m]
    for _zid, poly, _lim in result.series.zones:
        xs += [x for x, _ in poly]
        ys += [y for _, y in poly]
    if not xs:
        return "<p>no positions logged</p>"
    p = Plot(
        (min(xs), max(xs)),
        (min(ys), max(ys)),
        width=900,
        height=520,
        x_label="x (m)",
        y_label="y (m)",
        equal_aspect=True,
    )
    for zid, poly, lim in result.series.zones:
        label = (
            f"{zid} ({'no-fly' if lim == 0 else f'{lim} m/s' if lim is not None else 'override'})"
        )
        p.polygon(poly, "#8d6e63", "rgba(141,110,99,0.12)", label)
    for pid, (x, y) in persons.items():
        p.circle(x, y, radius_m, "#c62828", "rgba(198,40,40,0.05)", "5 3")
        p.circle(x, y, 0.25, "#c62828", "#c62828")
        p.text(x, y, pid, "#c62828")
    for d, s in result.series.drones.items():
        k = stride(len(s.x_m), 3000)
        p.points(s.x_m[::k], s.y_m[::k], [speed_colour(v, v_max) for v in s.speed_mps[::k]], 1.4)
        if s.x_m:
            p.text(s.x_m[0], s.y_m[0], d)
    p.colourbar(v_max, "m/s")
    return p.svg()
