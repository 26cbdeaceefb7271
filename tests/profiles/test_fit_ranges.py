"""Every shipped fit is trusted only where its trials were run (issue 14, "Validity from the
data"): its valid range re-derived from the paper's row as typed into the profile (EC_i ± SD,
n, m), widened by no more than the margin the file states."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import pytest

from profiles.loading import list_airframes, load_airframe
from profiles.trial_range import (
    bracketed_speed_range_mps,
    model_bracketed_range_mps,
    possible_speed_range_mps,
    range_excess_mps,
)
from profiles.trials.build import build_profile
from profiles.trials.paper_rows import ROWS
from tests.trials.campaigns import make_synthetic

SHIPPED = [(a, m.tilt_deg) for a in list_airframes() for m in load_airframe(a).impact_models]


def _model(airframe_id: str, tilt: float):
    a = load_airframe(airframe_id)
    return a, next(m for m in a.impact_models if m.tilt_deg == tilt)


def test_every_paper_row_is_shipped() -> None:
    assert sorted(SHIPPED) == sorted((r.airframe_id, r.tilt_deg) for r in ROWS.values())


@pytest.mark.parametrize("key", SHIPPED)
def test_fit_ranges_stay_inside_the_trials_of_their_row(key: tuple[str, float]) -> None:
    airframe, model = _model(*key)
    row = next(r for r in ROWS.values() if (r.airframe_id, r.tilt_deg) == key)
    # The row as typed into the profile is the paper's row (typed again in paper_rows.py).
    s = model.spread
    assert s is not None and airframe.mass_kg == row.mass_kg and model.n_trials == 4
    assert (s.impact_energy_j, s.impact_energy_sd_j) == (row.ec_i_j, row.ec_i_sd_j)
    # Re-derived by hand: EC_i within x̄ ± s/√n lies between two trials; v = sqrt(2 EC_i / m).
    half = row.ec_i_sd_j / math.sqrt(4)
    lo = math.sqrt(2 * (row.ec_i_j - half) / row.mass_kg)
    hi = math.sqrt(2 * (row.ec_i_j + half) / row.mass_kg)
    assert model_bracketed_range_mps(model, airframe.mass_kg) == pytest.approx((lo, hi), 1e-12)
    margin = model.range_margin_mps
    for fit in (model.restitution, model.contact_duration_s):
        f_lo, f_hi = fit.valid_speed_mps
        assert f_lo >= lo - margin and f_hi <= hi + margin, (key, fit.valid_speed_mps, lo, hi)
        assert f_lo <= model.tested_speed_mps <= f_hi  # the row's mean speed is inside
    assert range_excess_mps(model, airframe.mass_kg) == 0.0


def test_the_check_fails_on_the_issues_repro(tmp_path: Path) -> None:
    """Issue 14's repro: the carbon profile with valid_speed_mps = [3.0, 3.7] at 0°."""
    text = resources.files("profiles").joinpath("data/airframes/cognifly-carbon.toml").read_text()
    bad = text.replace("valid_speed_mps = [3.209, 3.277]", "valid_speed_mps = [3.0, 3.7]")
    assert bad != text
    path = tmp_path / "wide.toml"
    path.write_text(bad, encoding="utf-8")
    airframe = load_airframe(path)
    excess = range_excess_mps(airframe.impact_models[0], airframe.mass_kg)
    assert excess == pytest.approx(3.7 - math.sqrt(2 * 1.45 / 0.27))  # 0.42 m/s too far
    # A stated margin that covers it makes it pass: the margin is the only widening allowed.
    wide = airframe.impact_models[0].model_copy(update={"range_margin_mps": 0.5})
    assert range_excess_mps(wide, airframe.mass_kg) == 0.0


def test_bracketed_range_is_inside_every_sample_with_that_mean_and_sd() -> None:
    """The two bounds are exact for n = 4: extreme samples sit on them."""
    m = 0.5  # EC_i = v²/4 makes v = sqrt(4 EC_i) below
    # n - 1 equal values and one outlier: the minimum sits on x̄ - s/√n.
    xs = [1.0, 1.0, 1.0, 2.0]
    mean = sum(xs) / 4
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / 3)
    lo, _ = bracketed_speed_range_mps(m, mean, sd, 4)
    assert lo == pytest.approx(math.sqrt(4 * min(xs)))
    _, hi = possible_speed_range_mps(m, mean, sd, 4)
    assert hi == pytest.approx(math.sqrt(4 * max(xs)))  # Samuelson's bound is reached


def test_profile_build_writes_the_trials_range(tmp_path: Path) -> None:
    syn = make_synthetic(tmp_path / "c0", ["carbon-0"], trials=4, seed=3)
    profile, _ = build_profile(syn.campaign)
    speeds = [r.speed_mps for r in syn.campaign.results]
    model = profile.impact_models[0]
    for fit in (model.restitution, model.contact_duration_s):
        assert fit.valid_speed_mps == (min(speeds), max(speeds))
    assert model.range_margin_mps == 0.0
