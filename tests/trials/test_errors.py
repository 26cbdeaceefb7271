"""Bad trials and bad manifests fail with a message that names the trial, file and field."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from profiles.trials.errors import ManifestError, TrialError
from profiles.trials.manifest import load_manifest
from profiles.trials.pipeline import process_campaign
from profiles.trials.synth import write_campaign, write_csv
from profiles.trials.trial_data import read_csv


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_campaign(tmp_path_factory.mktemp("pristine"), ["flywoo-0"], 2, seed=2).parent


@pytest.fixture
def campaign(pristine: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "c"
    shutil.copytree(pristine, dst)
    return dst


def _edit_force(campaign: Path, trial: str, fn) -> None:
    path = campaign / "trials" / f"{trial}_force.csv"
    table = read_csv(trial, path)
    fn(table)
    write_csv(path, table)


def test_pristine_campaign_processes(campaign: Path) -> None:
    assert len(process_campaign(campaign / "manifest.toml").results) == 2


def test_no_impact_names_the_trial(campaign: Path) -> None:
    def weak(t: dict[str, np.ndarray]) -> None:
        for k in ("force_1_n", "force_2_n", "force_3_n"):
            t[k] = 0.02 * t[k]

    _edit_force(campaign, "flywoo-0-02", weak)
    with pytest.raises(TrialError, match=r"trial 'flywoo-0-02': no impact detected") as ei:
        process_campaign(campaign / "manifest.toml")
    assert ei.value.trial_id == "flywoo-0-02"
    assert "6 N onset" in str(ei.value)


def test_clipped_load_cell_names_trial_and_channel(campaign: Path) -> None:
    def clip(t: dict[str, np.ndarray]) -> None:
        t["force_2_n"] = np.minimum(t["force_2_n"], 0.6 * t["force_2_n"].max())

    _edit_force(campaign, "flywoo-0-01", clip)
    with pytest.raises(TrialError, match=r"trial 'flywoo-0-01': load cell 'force_2_n' is clipped"):
        process_campaign(campaign / "manifest.toml")


def test_full_scale_from_manifest(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    text = m.read_text().replace("[sensors]\n", "[sensors]\nload_cell_full_scale_n = 40.0\n")
    m.write_text(text)
    with pytest.raises(TrialError, match=r"trial 'flywoo-0-01': .*full scale 40 N"):
        process_campaign(m)


def test_mismatched_force_rate(campaign: Path) -> None:
    def resample(t: dict[str, np.ndarray]) -> None:
        t["time_s"] = t["time_s"][0] + np.arange(t["time_s"].size) / 5000.0

    _edit_force(campaign, "flywoo-0-02", resample)
    with pytest.raises(
        TrialError,
        match=r"trial 'flywoo-0-02': .*sampled at 5000\.0 Hz.*"
        r"force_rate_hz = 6250 Hz.*mismatched sample rates",
    ):
        process_campaign(campaign / "manifest.toml")


def test_mismatched_range_rate_in_manifest(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    m.write_text(m.read_text().replace("range_rate_hz = 1000.0", "range_rate_hz = 250.0"))
    with pytest.raises(TrialError, match=r"trial 'flywoo-0-01': .*_range\.csv.*1000\.0 Hz.*250"):
        process_campaign(m)


def test_slow_impact_is_rejected(campaign: Path) -> None:
    """Force above the onset but |v| <= 2.5 m/s: not an impact (the paper's Stage 3)."""
    from profiles.trials.params import PipelineParams

    with pytest.raises(TrialError, match=r"trial 'flywoo-0-01': impact rejected.*not above 5"):
        process_campaign(campaign / "manifest.toml", PipelineParams(min_impact_speed_mps=5.0))


def test_skip_bad_keeps_going(campaign: Path) -> None:
    _edit_force(
        campaign,
        "flywoo-0-01",
        lambda t: t.update(
            force_1_n=0 * t["force_1_n"], force_2_n=0 * t["force_2_n"], force_3_n=0 * t["force_3_n"]
        ),
    )
    c = process_campaign(campaign / "manifest.toml", skip_bad=True)
    assert [r.trial_id for r in c.results] == ["flywoo-0-02"]
    assert [e.trial_id for e in c.skipped] == ["flywoo-0-01"]


def test_manifest_errors_name_file_field_and_range(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    good = m.read_text()
    m.write_text(good.replace("mass_kg = 0.25", "mass_kg = -0.25"))
    with pytest.raises(ManifestError) as ei:
        load_manifest(m)
    msg = str(ei.value)
    assert str(m) in msg and "airframe.mass_kg" in msg and "greater than 0" in msg

    m.write_text(good.replace("tilt_deg = 0.0", "tilt_deg = 120.0", 1))
    with pytest.raises(ManifestError, match=r"trials\[0\]\.tilt_deg: .*less than or equal to 90"):
        load_manifest(m)

    m.write_text(good.replace("[sensors]\n", "[sensors]\nforce_rate = 6250\n"))
    with pytest.raises(ManifestError, match=r"sensors\.force_rate: Extra inputs"):
        load_manifest(m)

    m.write_text(good)
    (campaign / "trials" / "flywoo-0-02_range.csv").unlink()
    with pytest.raises(ManifestError, match=r"trials\[1\]\.range_csv: file not found"):
        load_manifest(m)


def test_missing_trigger_names_the_trial(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    lines = [ln for ln in m.read_text().splitlines() if "trigger_range_s" not in ln]
    m.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialError, match=r"trial 'flywoo-0-01': .*no trigger"):
        process_campaign(m)
