"""The plot report of `fleetsafe profile build --report DIR`: one self-contained HTML file.

Per configuration: E_r(v) and Δt(v) with the fit and its one-sided prediction bound. Per
trial: the force trace around the contact (raw sum, filtered, detected window, onset, peak),
the rangefinder distance with its rejected outliers, and the velocity estimates.
"""

from __future__ import annotations

from html import escape
from pathlib import Path

import numpy as np

from profiles.bench.build import Configuration
from profiles.bench.fits import PolyFit
from profiles.bench.params import FitParams, PipelineParams
from profiles.bench.pipeline import Campaign, TrialResult
from profiles.bench.svg import Band, Series, Span, chart
from profiles.bench.tables import fits_table, results_table, trials_table

CSS = (
    "body{font-family:sans-serif;max-width:1000px;margin:24px auto;color:#222}"
    "pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}"
    "h2{border-bottom:1px solid #ccc}"
)


def _fit_chart(
    c: Configuration, fit: PolyFit, name: str, scale: float, unit: str, side: int, confidence: float
) -> str:
    lo, hi = c.speed_range_mps
    grid = np.linspace(lo, hi, 50)
    series = [
        Series(fit.x, scale * fit.y, "#1f77b4", "trials", points=True),
        Series(grid, scale * fit.predict(grid), "#1f77b4", f"fit (order {fit.degree})"),
    ]
    bands: tuple[Band, ...] = ()
    if fit.dof >= 1 and fit.residual_sd is not None:
        edge = scale * fit.bound(grid, side, confidence)
        mean = scale * fit.predict(grid)
        lo_b, hi_b = (mean, edge) if side > 0 else (edge, mean)
        label = f"{'upper' if side > 0 else 'lower'} {confidence:.0%} prediction bound"
        bands = (Band(grid, lo_b, hi_b, "#ff7f0e", label),)
    return chart(f"{c.label}: {name}", "impact speed v (m/s)", f"{name}{unit}", series, bands)


def _trial_charts(r: TrialResult, params: PipelineParams) -> str:
    tr, w = r.trace, r.trace.window
    t, lo, hi = tr.force_time_s, w.start_s - 0.015, w.end_s + 0.025
    m = (t >= lo) & (t <= hi)
    ms = 1e3 * (t[m] - w.start_s)
    force = chart(
        f"{r.trial_id}: force (F_max {r.f_max_n:.1f} N, Δt {1e3 * r.duration_s:.1f} ms, "
        f"J {r.impulse_ns:.3f} N·s)",
        "time since contact start (ms)",
        "summed force (N)",
        [
            Series(ms, tr.force_raw_n[m], "#bbbbbb", "raw sum", width=0.8),
            Series(ms, tr.force_n[m], "#1f77b4", "filtered"),
            Series(ms, np.full(ms.size, params.force_onset_n), "#d62728", "onset", dash="4 3"),
            Series(
                np.array([1e3 * (r.peak_time_s - w.start_s)]),
                np.array([r.f_max_n]),
                "#d62728",
                "F_max",
                points=True,
            ),
        ],
        spans=(Span(0.0, 1e3 * w.duration_s, "#2ca02c", "contact window"),),
    )
    rt, ok = tr.range_time_s, ~tr.outlier
    dist = chart(
        f"{r.trial_id}: rangefinder ({r.n_outliers} outliers rejected, σ "
        f"{1e3 * r.range_sigma_m:.1f} mm)",
        "time since trigger (s)",
        "distance (m)",
        [
            Series(rt[ok], tr.distance_m[ok], "#1f77b4", "kept"),
            Series(rt[~ok], tr.distance_m[~ok], "#d62728", "outliers", points=True),
        ],
        spans=(Span(w.start_s, w.end_s, "#2ca02c", "contact"),),
    )
    # ±5-sample differences of the kept samples: readable, not the estimate (that is Kalman's)
    tk, dk = rt[ok], tr.distance_m[ok]
    vel = (dk[10:] - dk[:-10]) / (tk[10:] - tk[:-10])
    a, b = tr.approach, tr.rebound
    speed = chart(
        f"{r.trial_id}: velocity (v_i {r.speed_mps:.3f} m/s, v_r {r.rebound_speed_mps:.3f} "
        f"m/s, EC_r {100 * r.ec_r:.1f} %)",
        "time since trigger (s)",
        "d′(t) (m/s)",
        [
            Series(tk[5:-5], vel, "#bbbbbb", "10-sample differences", width=0.8),
            Series(a.time_s, a.velocity_mps, "#1f77b4", "Kalman, approach (forwards)", width=2),
            Series(b.time_s, b.velocity_mps, "#ff7f0e", "Kalman, rebound (backwards)", width=2),
        ],
        spans=(Span(w.start_s, w.end_s, "#2ca02c", "contact"),),
    )
    return force + "\n" + dist + "\n" + speed


def write_report(
    outdir: Path | str,
    campaign: Campaign,
    confs: tuple[Configuration, ...],
    fit: FitParams,
) -> Path:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>bench report: "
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
