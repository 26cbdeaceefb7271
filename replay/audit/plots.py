"""The audit report's figures, drawn as inline SVG with `profiles.chart`.

Speed against cap over time per drone; distance to the nearest person coloured by speed (the
paper's validation figure, bottom); trajectories coloured by speed with each person's
collaborative-space radius S(v_max) and the policy zones (the figure's top).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from profiles.chart.scale import ramp_colour
from profiles.chart.svg import Chart
from replay.audit.series import DroneSeries

if TYPE_CHECKING:
    from replay.audit.run import AuditResult


def _time_s(s: DroneSeries, t0: int) -> list[float]:
    return [(x - t0) / 1e9 for x in s.t_ns]


def _time_range(t: list[float]) -> tuple[float, float]:
    return (t[0], t[-1]) if t else (0.0, 1.0)


def speed_plot(d: str, s: DroneSeries, t0: int, v_max: float) -> str:
    t = _time_s(s, t0)
    top = max([v_max, *(c for c in s.cap_mps if math.isfinite(c))]) * 1.05
    p = Chart(
        _time_range(t),
        (0.0, top),
        height=220,
        x_label="log time (s)",
        y_label="speed (m/s)",
        note=f"drone {d}",
    )
    p.line(t, s.cap_mps, "#c62828", width=1.6, label="cap")
    p.line(t, s.output_mps, "#1565c0", width=1.2, label="output command")
    p.line(t, s.speed_mps, "#2e7d32", width=1.2, dash="4 2", label="measured")
    return p.svg()


def distance_plot(d: str, s: DroneSeries, t0: int, v_max: float, radius_m: float) -> str:
    t = _time_s(s, t0)
    finite = [x for x in s.distance_m if math.isfinite(x)]
    p = Chart(
        _time_range(t),
        (0.0, max([radius_m * 1.3, *finite])),
        height=220,
        x_label="log time (s)",
        y_label="distance to nearest person (m)",
        note=f"drone {d}",
    )
    # named by the text beside it rather than in a legend (the colour bar has that row)
    p.line(_time_range(t), (radius_m, radius_m), "#888", width=1.0, dash="6 3")
    p.points(t, s.distance_m, [ramp_colour(v, v_max) for v in s.speed_mps])
    p.text(_time_range(t)[0], radius_m, f"S(v_max) = {radius_m:.1f} m", "#666")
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
    p = Chart(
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
        p.points(s.x_m, s.y_m, [ramp_colour(v, v_max) for v in s.speed_mps], r=1.4)
        if s.x_m:
            p.text(s.x_m[0], s.y_m[0], d)
    p.colourbar(v_max, "m/s")
    return p.svg()
