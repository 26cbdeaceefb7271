"""On synthetic campaigns from each of the paper's five rows, the pipeline recovers the truth.

Tolerances (per trial, against the synthesizer's known values):
- impact speed v_i: 1.5 % (the paper's KF on a 0.1 s window, extrapolated to the contact)
- F_max: 2 %; J (rectified impulse): 2 %
- Δt: 1.5 ms or 5 %, whichever is larger (the pulse returns to zero tangentially)
- EC_r: 0.5 percentage points (speeds at the contact boundaries, not window means)
- contact start (trigger alignment): 0.6 ms (the paper states ±0.1 ms for its hardware)

At the paper's means (every trial at the row's means, only sensor noise; issue 14): EC_r
within 0.5 points and e within 1 % per trial, and no bias left (mean error of e within
0.3 %, of EC_r within 0.1 points). The per-trial error of e is the rangefinder's noise
(2 mm at 1 kHz: about 0.4 % of e, one SD); `fleetsafe bench trials --spread 0` prints it.
"""

from __future__ import annotations

import numpy as np
import pytest

from profiles.trials.paper_rows import ROWS
from profiles.trials.pipeline import process_campaign
from tests.trials.campaigns import Synthetic


@pytest.mark.parametrize("key", sorted(ROWS))
def test_recovers_each_trial(paper_campaigns: dict[str, Synthetic], key: str) -> None:
    syn = paper_campaigns[key]
    assert len(syn.campaign.results) == 4
    for r in syn.campaign.results:
        t = syn.truth[r.trial_id]
        assert r.speed_mps == pytest.approx(t["speed_mps"], rel=0.015), r.trial_id
        assert r.f_max_n == pytest.approx(t["f_max_n"], rel=0.02), r.trial_id
        assert r.impulse_ns == pytest.approx(t["impulse_ns"], rel=0.02), r.trial_id
        dt_tol = max(1.5e-3, 0.05 * float(t["duration_s"]))  # type: ignore[arg-type]
        assert r.duration_s == pytest.approx(t["duration_s"], abs=dt_tol), r.trial_id
        assert 100 * r.ec_r == pytest.approx(100 * float(t["ec_r"]), abs=0.5), r.trial_id  # type: ignore[arg-type]
        assert r.contact_start_s == pytest.approx(t["contact_start_s"], abs=6e-4), r.trial_id
        assert r.ec_i_j == pytest.approx(0.5 * r.mass_kg * r.speed_mps**2)


@pytest.mark.parametrize("key", sorted(ROWS))
def test_rebound_at_the_papers_means(means_campaigns: dict[str, Synthetic], key: str) -> None:
    syn = means_campaigns[key]
    assert len(syn.campaign.results) == 8
    ecr_err, e_err = [], []
    for r in syn.campaign.results:
        t = syn.truth[r.trial_id]
        ecr_err.append(100 * (r.ec_r - float(t["ec_r"])))  # type: ignore[arg-type]
        e_err.append(100 * (r.restitution / float(t["restitution"]) - 1))  # type: ignore[arg-type]
    assert max(abs(x) for x in ecr_err) <= 0.5, ecr_err
    assert max(abs(x) for x in e_err) <= 1.0, e_err
    assert abs(np.mean(e_err)) <= 0.3 and abs(np.mean(ecr_err)) <= 0.1, (e_err, ecr_err)


@pytest.mark.parametrize("key", ["carbon-0", "carbon-45"])
def test_rebound_without_an_accelerometer_is_unbiased_but_noisier(
    means_campaigns: dict[str, Synthetic], key: str
) -> None:
    """Without the accelerometer, each window's acceleration is its rangefinder curvature:
    no friction bias on average, but several times the noise of the accelerometer's."""
    syn = means_campaigns[key]
    text = syn.manifest.read_text()
    assert 'accel_column = "accel_mps2"' in text
    bare = syn.manifest.with_name("no-accelerometer.toml")
    bare.write_text(text.replace('accel_column = "accel_mps2"\n', ""))
    results = process_campaign(bare).results
    assert all(r.accel_delta_v_mps is None for r in results)
    e_err = [100 * (r.restitution / float(syn.truth[r.trial_id]["restitution"]) - 1)  # type: ignore[arg-type]
             for r in results]  # fmt: skip
    assert abs(np.mean(e_err)) <= 1.0, e_err
    assert max(abs(x) for x in e_err) <= 5.0, e_err


@pytest.mark.parametrize("key", sorted(ROWS))
def test_campaign_means_match_the_table_row(
    paper_campaigns: dict[str, Synthetic], key: str
) -> None:
    """Means over 4 trials land near the row: within 2.5 table SDs (4 draws) or 3 %."""
    row, res = ROWS[key], paper_campaigns[key].campaign.results
    f = np.mean([r.f_max_n for r in res])
    d = np.mean([r.duration_s for r in res])
    eci = np.mean([r.ec_i_j for r in res])
    assert abs(f - row.f_max_n) <= max(2.5 * row.f_max_sd_n, 0.03 * row.f_max_n)
    assert abs(d - row.duration_s) <= max(2.5 * row.duration_sd_s, 0.03 * row.duration_s)
    assert abs(eci - row.ec_i_j) <= max(2.5 * row.ec_i_sd_j, 0.03 * row.ec_i_j)


def test_synthetic_pulse_keeps_rigid_body_impulse(paper_campaigns: dict[str, Synthetic]) -> None:
    """The synthesizer's own promise: J = m v (1 + e) for every trial."""
    for key, syn in paper_campaigns.items():
        m = ROWS[key].mass_kg
        for t in syn.truth.values():
            v, e = float(t["speed_mps"]), float(t["restitution"])  # type: ignore[arg-type]
            assert float(t["impulse_ns"]) == pytest.approx(m * v * (1 + e), rel=1e-9)  # type: ignore[arg-type]
