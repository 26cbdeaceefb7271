"""Stage 2: injected rangefinder outliers are found and kept out of the speed estimate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from profiles.trials.manifest import load_manifest
from profiles.trials.params import PipelineParams
from profiles.trials.pipeline import process_trial
from profiles.trials.synth import SynthNoise
from profiles.trials.trial_data import load_trial
from profiles.trials.velocity import reject_outliers
from tests.trials.campaigns import make_synthetic


def test_median_rejection_on_a_ramp() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(500) * 1e-3
    d = 1.0 - 3.3 * t + 0.002 * rng.standard_normal(t.size)
    spikes = np.array([10, 57, 58, 200, 333, 498])
    d[spikes] += np.array([0.3, -0.2, 0.25, -0.9, 0.05, 0.4])
    d[120] = np.nan
    res = reject_outliers(d, 5, 3.0, 5e-4)
    assert set(spikes) | {120} <= set(np.flatnonzero(res.outlier))
    assert res.outlier.sum() <= len(spikes) + 1 + 5  # few false positives
    assert res.sigma_m == pytest.approx(0.002, rel=0.25)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory: pytest.TempPathFactory):
    noise = SynthNoise(outlier_fraction=0.06)
    return make_synthetic(tmp_path_factory.mktemp("outliers"), ["carbon-0"], 3, seed=5, noise=noise)


def test_injected_outliers_are_rejected(noisy) -> None:
    for r in noisy.campaign.results:
        injected = set(noisy.truth[r.trial_id]["outlier_indices"])
        flagged = set(np.flatnonzero(r.trace.outlier).tolist())
        assert len(injected) >= 30
        assert injected <= flagged, f"{r.trial_id}: missed {sorted(injected - flagged)}"
        assert len(flagged - injected) <= 0.02 * r.trace.distance_m.size
        assert r.speed_mps == pytest.approx(noisy.truth[r.trial_id]["speed_mps"], rel=0.015)
        assert r.ec_r == pytest.approx(noisy.truth[r.trial_id]["ec_r"], abs=0.015)


def test_without_rejection_the_estimate_is_wrong(noisy) -> None:
    """The rejection is what makes the estimate right: switch it off and the speeds drift."""
    path = Path(noisy.manifest)
    manifest = load_manifest(path)
    off = PipelineParams(outlier_sigma=1e6)
    worst = 0.0
    for entry in manifest.trials:
        data = load_trial(manifest, entry, path.parent, off)
        r = process_trial(data, manifest.airframe.mass_kg, off)
        t = noisy.truth[entry.id]
        worst = max(worst, abs(r.ec_r - t["ec_r"]), abs(r.speed_mps / t["speed_mps"] - 1))
    assert worst > 0.02


def test_centimetre_quantization_is_not_an_outlier_storm(tmp_path: Path) -> None:
    """A TFmini-S reports whole centimetres: its steps must not read as outliers."""
    noise = SynthNoise(range_quantum_m=0.01, range_sigma_m=0.002)
    syn = make_synthetic(tmp_path, ["carbon-0"], 3, seed=1, noise=noise)
    for r in syn.campaign.results:
        injected = set(syn.truth[r.trial_id]["outlier_indices"])
        flagged = set(np.flatnonzero(r.trace.outlier).tolist())
        assert injected <= flagged and len(flagged - injected) <= 5, r.trial_id
        assert r.speed_mps == pytest.approx(syn.truth[r.trial_id]["speed_mps"], rel=0.015)
