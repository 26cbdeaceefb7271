"""Text tables: the paper's "Experimental Results" (mean ± SD), the fits, and per trial."""

from __future__ import annotations

import numpy as np

from profiles.trials.build import Configuration, sample_sd
from profiles.trials.pipeline import TrialResult


def _grid(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [" | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    return "\n".join(lines)


def _pm(x: np.ndarray, scale: float, fmt: str) -> str:
    return f"{scale * x.mean():{fmt}} ± {scale * sample_sd(x):{fmt}}"


def results_table(confs: tuple[Configuration, ...]) -> str:
    """The paper's "Experimental Results" table: mean ± SD per configuration."""
    head = [
        "Configuration",
        "n",
        "v_i (m/s)",
        "F_max (N)",
        "Δt_J (ms)",
        "J (N·s)",
        "EC_i (J)",
        "EC_r (%)",
    ]
    rows = [head]
    for c in confs:
        rows.append(
            [
                c.label,
                str(len(c.results)),
                _pm(c.column("speed_mps"), 1, ".3f"),
                _pm(c.column("f_max_n"), 1, ".1f"),
                _pm(c.column("duration_s"), 1e3, ".1f"),
                _pm(c.column("impulse_ns"), 1, ".3f"),
                _pm(c.column("ec_i_j"), 1, ".2f"),
                _pm(c.column("ec_r"), 100, ".1f"),
            ]
        )
    return _grid(rows)


def fits_table(confs: tuple[Configuration, ...]) -> str:
    lines = []
    for c in confs:
        for name, f, scale, unit in (
            ("E_r", c.restitution, 1.0, ""),
            ("Δt", c.duration, 1e3, " ms"),
        ):
            coeffs = ", ".join(f"{scale * k:.5g}" for k in f.coeffs)
            r2 = "n/a" if f.r2 is None else f"{f.r2:.3f}"
            lines.append(
                f"{c.label:<22} {name:<3} order {f.degree}  coeffs [{coeffs}]{unit}  "
                f"R² {r2}  MAE {scale * f.mae:.4g}{unit}  on {c.speed_range_mps[0]:.3f}–"
                f"{c.speed_range_mps[1]:.3f} m/s"
            )
    return "\n".join(lines)


def trials_table(results: tuple[TrialResult, ...]) -> str:
    """Per trial; Δv checks the rangefinder's v_i + v_r against the impulse J/m and, when an
    accelerometer is logged, against its integral over the contact."""
    rows = [
        [
            "Trial",
            "tilt",
            "v_i (m/s)",
            "v_r (m/s)",
            "F_max (N)",
            "Δt (ms)",
            "J (N·s)",
            "EC_r (%)",
            "Δv: v_i+v_r, J/m, ∫a (m/s)",
            "outliers",
        ]
    ]
    for r in results:
        acc = "-" if r.accel_delta_v_mps is None else f"{r.accel_delta_v_mps:.2f}"
        dv = f"{r.speed_mps + r.rebound_speed_mps:.2f}/{r.impulse_ns / r.mass_kg:.2f}/{acc}"
        rows.append(
            [
                r.trial_id,
                f"{r.tilt_deg:g}°",
                f"{r.speed_mps:.3f}",
                f"{r.rebound_speed_mps:.3f}",
                f"{r.f_max_n:.1f}",
                f"{1e3 * r.duration_s:.1f}",
                f"{r.impulse_ns:.3f}",
                f"{100 * r.ec_r:.1f}",
                dv,
                str(r.n_outliers),
            ]
        )
    return _grid(rows)
