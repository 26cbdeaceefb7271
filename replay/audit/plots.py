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
from replay.audit.series import DroneSeries, Plotted

if TYPE_CHECKING:
    from replay.audit.run import AuditResult


def _time_s(t_ns: list[int], t0: int) -> list[float]:
    return [(x - t0) / 1e9 for x in t_ns]


def _time_range(t: list[float]) -> tuple[float, float]:
    return (t[0], t[-1]) if t else (0.0, 1.0)


def _note(d: str, p: Plotted) -> str:
    if not p.width_ns:
        return f"drone {d}"
    return f"drone {d}: each point sums up {p.width_ns / 1e6:g} ms of log (lowest and highest)"


def speed_plot(d: str, s: DroneSeries, t0: int, v_max: float) -> str:
    pl = s.plotted()
    t = _time_s(pl.line_t_ns, t0)
    top = max([v_max, *(c for c in pl.cap_mps if math.isfinite(c))]) * 1.05
    p = Chart(
        _time_range(t),
        (0.0, top),
        height=220,
        x_label="log time (s)",
        y_label="speed (m/s)",
        note=_note(d, pl),
    )
    p.line(t, pl.cap_mps, "#c62828", width=1.6, label="cap")
    p.line(t, pl.output_mps, "#1565c0", width=1.2, label="output command")
    p.line(t, pl.speed_mps, "#2e7d32", width=1.2, dash="4 2", label="measured")
    return p.svg()


def distance_plot(d: str, s: DroneSeries, t0: int, v_max: float, radius_m: float) -> str:
    pl = s.plotted()
    t = _time_s(pl.point_t_ns, t0)
    finite = [x for x in pl.distance_m if math.isfinite(x)]
    p = Chart(
        _time_range(t),
        (0.0, max([radius_m * 1.3, *finite])),
        height=220,
        x_label="log time (s)",
        y_label="distance to nearest person (m)",
        note=_note(d, pl).replace("(lowest and highest)", "(its closest approach)"),
    )
    # named by the text beside it rather than in a legend (the colour bar has that row)
    p.line(_time_range(t), (radius_m, radius_m), "#888", width=1.0, dash="6 3")
    p.points(t, pl.distance_m, [ramp_colour(v, v_max) for v in pl.distance_speed_mps])
    p.text(_time_range(t)[0], radius_m, f"S(v_max) = {radius_m:.1f} m", "#666")
    p.colourbar(v_max, "m/s")
    return p.svg()


def trajectory_plot(result: AuditResult, v_max: float, radius_m: float) -> str:
    xs: list[float] = []
    ys: list[float] = []
    drawn = {d: s.plotted() for d, s in result.series.drones.items()}
    for pl in drawn.values():
        xs += [x for x in pl.x_m if math.isfinite(x)]
        ys += [y for y in pl.y_m if math.isfinite(y)]
    persons = result.series.person_means()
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
    for d, pl in drawn.items():
        p.points(pl.x_m, pl.y_m, [ramp_colour(v, v_max) for v in pl.xy_speed_mps], r=1.4)
        if pl.x_m:
            p.text(pl.x_m[0], pl.y_m[0], d)
    p.colourbar(v_max, "m/s")
    return p.svg()
