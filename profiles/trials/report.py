"""The plot report of `fleetsafe profile build --report DIR`: one self-contained HTML file.

Per configuration: E_r(v) and Δt(v) with the fit and its one-sided prediction bound. Per
trial: the force trace around the contact (raw sum, filtered, detected window, onset, peak),
the rangefinder distance with its rejected outliers, and the velocity estimates.
"""

from __future__ import annotations

from html import escape
from pathlib import Path

import numpy as np

from profiles.chart.svg import Chart
from profiles.trials.build import Configuration
from profiles.trials.fits import PolyFit
from profiles.trials.impact import ContactWindow
from profiles.trials.params import FitParams, PipelineParams
from profiles.trials.pipeline import Campaign, TrialResult
from profiles.trials.tables import fits_table, results_table, trials_table

CSS = (
    "body{font-family:sans-serif;max-width:1000px;margin:24px auto;color:#222}"
    "pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}"
    "h2{border-bottom:1px solid #ccc}"
)


def _chart(title: str, x_label: str, y_label: str) -> Chart:
    return Chart(width=760, height=300, title=title, x_label=x_label, y_label=y_label)


def _since_trigger(title: str, y_label: str, contact: ContactWindow) -> Chart:
    """A chart over the time since the trigger, with the contact marked."""
    ch = _chart(title, "time since trigger (s)", y_label)
    ch.span(contact.start_s, contact.end_s, "#2ca02c", "contact")
    return ch


def _fit_chart(
    c: Configuration, fit: PolyFit, name: str, scale: float, unit: str, side: int, confidence: float
) -> str:
    lo, hi = c.speed_range_mps
    grid = np.linspace(lo, hi, 50)
    mean = scale * fit.predict(grid)
    ch = _chart(f"{c.label}: {name}", "impact speed v (m/s)", f"{name}{unit}")
    if fit.dof >= 1 and fit.residual_sd is not None:
        edge = scale * fit.bound(grid, side, confidence)
        lo_b, hi_b = (mean, edge) if side > 0 else (edge, mean)
        label = f"{'upper' if side > 0 else 'lower'} {confidence:.0%} prediction bound"
        ch.band(grid, lo_b, hi_b, "#ff7f0e", label)
    ch.points(fit.x, scale * fit.y, "#1f77b4", r=3, label="trials")
    ch.line(grid, mean, "#1f77b4", width=1.3, label=f"fit (order {fit.degree})")
    return ch.svg()


def _trial_charts(r: TrialResult, params: PipelineParams) -> str:
    tr, w = r.trace, r.trace.window
    t, lo, hi = tr.force_time_s, w.start_s - 0.015, w.end_s + 0.025
    m = (t >= lo) & (t <= hi)
    ms = 1e3 * (t[m] - w.start_s)
    force = _chart(
        f"{r.trial_id}: force (F_max {r.f_max_n:.1f} N, Δt {1e3 * r.duration_s:.1f} ms, "
        f"J {r.impulse_ns:.3f} N·s)",
        "time since contact start (ms)",
        "summed force (N)",
    )
    force.span(0.0, 1e3 * w.duration_s, "#2ca02c", "contact window")
    force.line(ms, tr.force_raw_n[m], "#bbbbbb", width=0.8, label="raw sum")
    force.line(ms, tr.force_n[m], "#1f77b4", width=1.3, label="filtered")
    force.line(ms, np.full(ms.size, params.force_onset_n), "#d62728", dash="4 3", label="onset")
    force.points([1e3 * (r.peak_time_s - w.start_s)], [r.f_max_n], "#d62728", r=3, label="F_max")

    rt, ok = tr.range_time_s, ~tr.outlier
    dist = _since_trigger(
        f"{r.trial_id}: rangefinder ({r.n_outliers} outliers rejected, σ "
        f"{1e3 * r.range_sigma_m:.1f} mm)",
        "distance (m)",
        w,
    )
    dist.line(rt[ok], tr.distance_m[ok], "#1f77b4", width=1.3, label="kept")
    dist.points(rt[~ok], tr.distance_m[~ok], "#d62728", r=3, label="outliers")

    # ±5-sample differences of the kept samples: readable, not the estimate (that is Kalman's)
    tk, dk = rt[ok], tr.distance_m[ok]
    vel = (dk[10:] - dk[:-10]) / (tk[10:] - tk[:-10])
    a, b = tr.approach, tr.rebound
    speed = _since_trigger(
        f"{r.trial_id}: velocity (v_i {r.speed_mps:.3f} m/s, v_r {r.rebound_speed_mps:.3f} "
        f"m/s, EC_r {100 * r.ec_r:.1f} %)",
        "d′(t) (m/s)",
        w,
    )
    speed.line(tk[5:-5], vel, "#bbbbbb", width=0.8, label="10-sample differences")
    speed.line(a.time_s, a.velocity_mps, "#1f77b4", width=2, label="Kalman, approach (forwards)")
    speed.line(b.time_s, b.velocity_mps, "#ff7f0e", width=2, label="Kalman, rebound (backwards)")
    return "\n".join(ch.svg() for ch in (force, dist, speed))


def write_report(
    outdir: Path | str,
    campaign: Campaign,
    confs: tuple[Configuration, ...],
    fit: FitParams,
) -> Path:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>impact trials report: "
        f"{escape(campaign.manifest.airframe.id)}</title><style>{CSS}</style></head><body>",
        f"<h1>Bench report: {escape(campaign.manifest.airframe.name)}</h1>",
        f"<p>Manifest <code>{escape(str(campaign.path))}</code>, campaign date "
        f"{escape(campaign.manifest.date)}, mass {campaign.manifest.airframe.mass_kg} kg.</p>",
        f"<h2>Results (mean ± SD)</h2><pre>{escape(results_table(confs))}</pre>",
        f"<h2>Fits</h2><pre>{escape(fits_table(confs))}</pre>",
        f"<h2>Trials</h2><pre>{escape(trials_table(campaign.results))}</pre>",
    ]
    if campaign.skipped:
        items = "".join(f"<li>{escape(str(e))}</li>" for e in campaign.skipped)
        parts.append(f"<h2>Skipped trials</h2><ul>{items}</ul>")
    for c in confs:
        parts.append(f"<h2>{escape(c.label)}: fits</h2>")
        parts.append(_fit_chart(c, c.restitution, "E_r", 1.0, "", +1, fit.confidence))
        parts.append(_fit_chart(c, c.duration, "Δt", 1e3, " (ms)", -1, fit.confidence))
        for r in c.results:
            parts.append(f"<h2>{escape(r.trial_id)}</h2>")
            parts.append(_trial_charts(r, campaign.params))
    parts.append("</body></html>")
    path = outdir / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
