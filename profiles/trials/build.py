"""From processed trials to an `AirframeProfile`: per-orientation statistics, fits, TOML.

One `ImpactModel` per tilt in the campaign:
- restitution: E_r(v) = (v_r/v_i)² fitted over the trials' speeds (`fits.select_fit`);
- contact_duration_s: the constant mean Δt (default), or a fit when `duration_model = "poly"`;
- peak_to_average_ratio: mean of F_max·Δt/J over the trials (the shipped profiles' definition);
- f_max_n, f_max_sd_n, tested_speed_mps (mean v_i), n_trials, impulse_ns (mean J), spread;
- provenance: the manifest path, the campaign date, R² and MAE of the E_r fit, and in its notes
  the Δt fit, the ratio and whether the conservative bounds were stored.
With `conservative`, the stored E_r is its upper prediction bound, Δt its lower one and the
ratio its upper one (see `fits`), all at `FitParams.confidence`.
"""

from __future__ import annotations

import datetime as dt
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from profiles.models import AirframeProfile, BenchSpread, ImpactModel, Polynomial, Provenance
from profiles.trials.errors import FitError
from profiles.trials.fits import PolyFit, conservative_coeffs, select_fit, valid_range
from profiles.trials.params import FitParams
from profiles.trials.pipeline import Campaign, TrialResult


def sample_sd(x: np.ndarray) -> float:
    return float(x.std(ddof=1)) if x.size > 1 else 0.0


@dataclass(frozen=True)
class Configuration:
    """The trials of one orientation, with their fits."""

    label: str
    tilt_deg: float
    results: tuple[TrialResult, ...]
    restitution: PolyFit
    duration: PolyFit
    ratio: PolyFit  # constant fit of F_max·Δt/J
    speed_range_mps: tuple[float, float]

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.results], dtype=np.float64)


def configurations(campaign: Campaign, fit: FitParams) -> tuple[Configuration, ...]:
    out = []
    aid = campaign.manifest.airframe.id
    for tilt in sorted({r.tilt_deg for r in campaign.results}):
        rs = tuple(r for r in campaign.results if r.tilt_deg == tilt)
        v = np.array([r.speed_mps for r in rs])
        er = np.array([r.ec_r for r in rs])
        dur = np.array([r.duration_s for r in rs])
        ratio = np.array([r.peak_to_average for r in rs])
        max_dur = fit.max_degree if fit.duration_model == "poly" else 0
        label = f"{aid}-{tilt:g}°"
        try:
            speed_range = valid_range(v, fit.range_margin_mps)
        except FitError as err:
            raise FitError(f"{label}: {err}") from None
        out.append(
            Configuration(
                label=label,
                tilt_deg=tilt,
                results=rs,
                restitution=select_fit(v, er, fit.max_degree, fit.min_residual_dof),
                duration=select_fit(v, dur, max_dur, fit.min_residual_dof),
                ratio=select_fit(v, ratio, 0, fit.min_residual_dof),
                speed_range_mps=speed_range,
            )
        )
    if not out:
        raise FitError(f"{campaign.path}: no processed trials to build a profile from")
    return tuple(out)


def _stored(c: Configuration, fit: FitParams) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """(E_r coeffs, Δt coeffs, ratio) to store: means, or the conservative bounds."""
    if not fit.conservative:
        return c.restitution.coeffs, c.duration.coeffs, max(1.0, c.ratio.coeffs[0])
    try:
        er = conservative_coeffs(c.restitution, +1, fit.confidence, c.speed_range_mps)
        du = conservative_coeffs(c.duration, -1, fit.confidence, c.speed_range_mps)
        ratio = float(c.ratio.bound(c.ratio.x.mean(), +1, fit.confidence)[0])
    except FitError as err:
        raise FitError(f"{c.label}: conservative bounds: {err}") from None
    lowest = min(
        Polynomial(coeffs=du, valid_speed_mps=c.speed_range_mps)(v)
        for v in np.linspace(*c.speed_range_mps, 33)
    )
    if lowest <= 0.0:
        raise FitError(
            f"{c.label}: the lower {fit.confidence:.0%} prediction bound of Δt reaches "
            f"{1e3 * lowest:.1f} ms: too much scatter for n = {len(c.results)} trials; add "
            "trials or lower the confidence"
        )
    return er, du, max(1.0, ratio)


def _notes(c: Configuration, fit: FitParams) -> str:
    d = c.duration
    r2 = "n/a" if d.r2 is None else f"{d.r2:.3f}"
    kind = "upper/lower one-sided" if fit.conservative else "mean fits;"
    return (
        f"E_r: order {c.restitution.degree} of {len(c.results)} trials, LOO MAE "
        f"{c.restitution.loo_mae if c.restitution.loo_mae is not None else float('nan'):.4f}. "
        f"Δt: order {d.degree}, MAE {1e3 * d.mae:.2f} ms, R² {r2}. "
        f"Peak/average F_max·Δt/J: {c.ratio.coeffs[0]:.3f}. "
        f"Stored: {kind} {fit.confidence:.0%} prediction bounds"
        f"{'' if fit.conservative else ' not applied'}. "
        f"Built {dt.date.today().isoformat()} by `fleetsafe profile build`."
    )


def impact_model(c: Configuration, campaign: Campaign, fit: FitParams) -> ImpactModel:
    er, du, ratio = _stored(c, fit)
    f_max, dur = c.column("f_max_n"), c.column("duration_s")
    eci, ecr, imp = c.column("ec_i_j"), c.column("ec_r"), c.column("impulse_ns")
    many = len(c.results) > 1
    return ImpactModel(
        tilt_deg=c.tilt_deg,
        restitution=Polynomial(coeffs=er, valid_speed_mps=c.speed_range_mps),
        contact_duration_s=Polynomial(coeffs=du, valid_speed_mps=c.speed_range_mps),
        peak_to_average_ratio=ratio,
        f_max_n=float(f_max.mean()),
        f_max_sd_n=sample_sd(f_max),
        tested_speed_mps=float(c.column("speed_mps").mean()),
        n_trials=len(c.results),
        impulse_ns=float(imp.mean()),
        range_margin_mps=fit.range_margin_mps,
        provenance=Provenance(
            source=str(campaign.path),
            date=campaign.manifest.date,
            r2=c.restitution.r2,
            mae=c.restitution.mae,
            notes=_notes(c, fit),
        ),
        spread=BenchSpread(
            impact_energy_j=float(eci.mean()),
            impact_energy_sd_j=sample_sd(eci) if many else None,
            rebound_energy_fraction=float(ecr.mean()),
            rebound_energy_sd=sample_sd(ecr) if many else None,
            contact_duration_mean_s=float(dur.mean()),
            contact_duration_sd_s=sample_sd(dur) if many else None,
            impulse_sd_ns=sample_sd(imp) if many else None,
        ),
    )


def build_profile(
    campaign: Campaign, fit: FitParams | None = None
) -> tuple[AirframeProfile, tuple[Configuration, ...]]:
    fit = fit or FitParams()
    confs = configurations(campaign, fit)
    a = campaign.manifest.airframe
    profile = AirframeProfile(
        id=a.id,
        name=a.name,
        mass_kg=a.mass_kg,
        max_speed_mps=a.max_speed_mps,
        max_decel_mps2=a.max_decel_mps2,
        radius_m=a.radius_m,
        impact_models=tuple(impact_model(c, campaign, fit) for c in confs),
        notes=a.notes,
    )
    return profile, confs


def _rounded(x: object) -> object:
    """Floats to 7 significant digits, for a readable file (far below the bench's precision)."""
    if isinstance(x, float):
        return float(f"{x:.7g}")
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_rounded(v) for v in x]
    return x


def profile_toml(profile: AirframeProfile, source: Path | str) -> str:
    body = tomli_w.dumps(_rounded(profile.model_dump(mode="json", exclude_none=True)))  # type: ignore[arg-type]
    text = (
        f"# Airframe profile built by `fleetsafe profile build` from {source}\n"
        "# SI units; polynomials p(v) = sum(coeffs[i] * v**i), v in m/s.\n"
        "# Each fit's valid_speed_mps is the range of the trials that made it,\n"
        "# [min v_i, max v_i], widened by range_margin_mps on each side; outside it the\n"
        "# policy's extrapolation rule applies.\n\n" + body
    )
    AirframeProfile.model_validate(tomllib.loads(text))  # what we write must load
    return text
