"""The speeds a bench row's trials were run at, from its published mean and SD of EC_i.

A fit is trusted only where trials were run (docs/profiles.md, "Validity from the data"). The
paper publishes each row as mean ± sample SD (n = 4) of the impact energy EC_i, not the
individual trials, so the trials' own range is not printed. Two exact bounds follow from the
mean x̄ and the sample SD s of n values alone:

- **bracketed**: x̄ ± s/√n. Every n values with that mean and SD have their minimum at or below
  x̄ − s/√n and their maximum at or above x̄ + s/√n (the tightest case is n − 1 equal values and
  one outlier). So each energy in it lies between two measured trials: an interpolation.
- **possible**: x̄ ± s·(n − 1)/√n (Samuelson's inequality). No trial can lie outside it.

Speeds follow from v = sqrt(2·EC_i/m), which is monotonic. A shipped fit's `valid_speed_mps`
is the bracketed range widened by at most the model's stated `range_margin_mps`;
`profile build`, which has the trials themselves, uses their [min v_i, max v_i] the same way.
"""

from __future__ import annotations

import math

from profiles.models import ImpactModel


def _speed_mps(energy_j: float, mass_kg: float) -> float:
    return math.sqrt(2.0 * max(energy_j, 0.0) / mass_kg)


def bracketed_speed_range_mps(
    mass_kg: float, ec_i_j: float, ec_i_sd_j: float, n_trials: int
) -> tuple[float, float]:
    """Speeds certainly between two of the row's trials: EC_i within x̄ ± s/√n."""
    half = ec_i_sd_j / math.sqrt(n_trials)
    return _speed_mps(ec_i_j - half, mass_kg), _speed_mps(ec_i_j + half, mass_kg)


def possible_speed_range_mps(
    mass_kg: float, ec_i_j: float, ec_i_sd_j: float, n_trials: int
) -> tuple[float, float]:
    """Speeds outside which no trial of the row can lie: EC_i within x̄ ± s·(n − 1)/√n."""
    half = ec_i_sd_j * (n_trials - 1) / math.sqrt(n_trials)
    return _speed_mps(ec_i_j - half, mass_kg), _speed_mps(ec_i_j + half, mass_kg)


def model_bracketed_range_mps(model: ImpactModel, mass_kg: float) -> tuple[float, float] | None:
    """The bracketed range of a model's own row (its `spread`), or None without EC_i ± SD."""
    s = model.spread
    if s is None or s.impact_energy_j is None or s.impact_energy_sd_j is None:
        return None
    if model.n_trials < 2:
        return None
    return bracketed_speed_range_mps(
        mass_kg, s.impact_energy_j, s.impact_energy_sd_j, model.n_trials
    )


def range_excess_mps(model: ImpactModel, mass_kg: float) -> float:
    """How far (m/s) either fit's valid range reaches beyond its row's bracketed range plus the
    stated `range_margin_mps`; 0.0 when both stay inside (or the row gives no EC_i ± SD)."""
    bracket = model_bracketed_range_mps(model, mass_kg)
    if bracket is None:
        return 0.0
    lo, hi = bracket[0] - model.range_margin_mps, bracket[1] + model.range_margin_mps
    excess = 0.0
    for fit in (model.restitution, model.contact_duration_s):
        f_lo, f_hi = fit.valid_speed_mps
        excess = max(excess, lo - f_lo, f_hi - hi)
    return excess
