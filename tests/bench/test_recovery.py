"""On synthetic campaigns from each of the paper's five rows, the pipeline recovers the truth.

Tolerances (per trial, against the synthesizer's known values):
- impact speed v_i: 1.5 % (the paper's KF on a 0.1 s window; rail friction biases it ~+0.3 %)
- F_max: 2 %; J (rectified impulse): 2 %
- Δt: 1.5 ms or 5 %, whichever is larger (the pulse returns to zero tangentially)
- EC_r: 1.5 percentage points (friction during the windows biases it ~−0.4 pp)
- contact start (trigger alignment): 0.6 ms (the paper states ±0.1 ms for its hardware)
"""

from __future__ import annotations

import numpy as np
import pytest

from profiles.bench.paper_rows import ROWS
from tests.bench.campaigns import Synthetic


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
        assert 100 * r.ec_r == pytest.approx(100 * float(t["ec_r"]), abs=1.5), r.trial_id  # type: ignore[arg-type]
        assert r.contact_start_s == pytest.approx(t["contact_start_s"], abs=6e-4), r.trial_id
        assert r.ec_i_j == pytest.approx(0.5 * r.mass_kg * r.speed_mps**2)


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
