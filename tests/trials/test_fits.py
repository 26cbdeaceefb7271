"""Fits: order selection with the small-n guard, R²/MAE, t prediction bounds, conservatism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import t as student_t

from profiles.trials.errors import FitError
from profiles.trials.fits import conservative_coeffs, fit_degree, select_fit, valid_range


def test_recovers_a_known_line_and_reports_quality() -> None:
    rng = np.random.default_rng(0)
    v = np.linspace(2.8, 4.0, 10)
    y = 0.30 - 0.04 * v + 0.002 * rng.standard_normal(v.size)
    f = select_fit(v, y, max_degree=2, min_residual_dof=2)
    assert f.degree == 1
    assert f.coeffs[1] == pytest.approx(-0.04, abs=0.006)
    assert f.r2 is not None and f.r2 > 0.9
    assert f.mae == pytest.approx(np.mean(np.abs(y - f.predict(v))))


def test_small_n_guard_and_constant_data() -> None:
    v = np.array([3.1, 3.3, 3.4, 3.6])
    y = np.array([0.10, 0.30, 0.20, 0.40])
    assert select_fit(v, y, 4, 2).degree <= 1  # n = 4: order + 1 + 2 <= 4
    noise = np.array([0.150, 0.149, 0.151, 0.150])
    f = select_fit(v, noise, 2, 2)
    assert f.degree == 0 and f.r2 is None
    assert select_fit(np.full(4, 3.3), y, 2, 2).degree == 0  # one speed: a constant


def test_constant_prediction_bound_is_the_textbook_one() -> None:
    y = np.array([0.036, 0.040, 0.033, 0.035])
    f = fit_degree(np.array([3.1, 3.2, 3.3, 3.4]), y, 0)
    tq = student_t.ppf(0.95, 3)
    expect = y.mean() - tq * y.std(ddof=1) * np.sqrt(1 + 1 / 4)
    assert f.bound(3.2, -1, 0.95)[0] == pytest.approx(expect)
    with pytest.raises(FitError, match="more trials than parameters"):
        fit_degree(np.array([3.3]), np.array([0.03]), 0).bound(3.3, 1, 0.95)


def test_conservative_polynomial_is_on_the_safe_side_of_the_bound() -> None:
    v = np.array([2.9, 3.1, 3.3, 3.5, 3.8, 4.0])
    y = np.array([0.16, 0.155, 0.15, 0.141, 0.137, 0.13])
    f = select_fit(v, y, 2, 2)
    rng_ = valid_range(v, 0.1)
    up = np.polynomial.polynomial.Polynomial(conservative_coeffs(f, +1, 0.95, rng_))
    lo = np.polynomial.polynomial.Polynomial(conservative_coeffs(f, -1, 0.95, rng_))
    grid = np.linspace(*rng_, 33)
    assert np.all(up(grid) >= f.bound(grid, +1, 0.95) - 1e-12)
    assert np.all(lo(grid) <= f.bound(grid, -1, 0.95) + 1e-12)
    assert np.all(up(grid) > f.predict(grid)) and np.all(lo(grid) < f.predict(grid))


def test_valid_range_is_the_trials_range_widened_only_by_the_margin() -> None:
    assert valid_range(np.array([3.32, 3.30, 3.31]), 0.0) == (3.30, 3.32)
    assert valid_range(np.array([3.30, 3.32]), 0.05) == pytest.approx((3.25, 3.37))
    assert valid_range(np.array([0.02, 0.5]), 0.05) == pytest.approx((0.0, 0.55))  # never < 0
    with pytest.raises(FitError, match=r"every trial is at 3\.3000 m/s.*--range-margin-mps"):
        valid_range(np.array([3.3, 3.3]), 0.0)


def test_single_trial_builds_but_cannot_be_conservative(tmp_path) -> None:
    from profiles.trials.build import build_profile
    from profiles.trials.params import FitParams
    from tests.trials.campaigns import make_synthetic

    syn = make_synthetic(tmp_path / "one", ["flywoo-0"], trials=1, seed=1)
    # One trial is one speed: no range without a stated margin.
    with pytest.raises(FitError, match=r"flywoo-flylens-0°: every trial is at .*margin"):
        build_profile(syn.campaign)
    prof, _ = build_profile(syn.campaign, FitParams(range_margin_mps=0.05))
    model = prof.impact_models[0]
    lo, hi = model.restitution.valid_speed_mps
    v = syn.campaign.results[0].speed_mps
    assert (lo, hi) == pytest.approx((v - 0.05, v + 0.05)) and model.range_margin_mps == 0.05
    assert prof.impact_models[0].n_trials == 1 and prof.impact_models[0].f_max_sd_n == 0.0
    with pytest.raises(FitError, match=r"flywoo-flylens-0°: conservative bounds: .*n = 1"):
        build_profile(syn.campaign, FitParams(conservative=True, range_margin_mps=0.05))
