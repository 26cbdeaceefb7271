"""The trial format: units, trigger columns, per-campaign pipeline thresholds, alignment."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from profiles.trials.align import rising_edge_s
from profiles.trials.errors import ManifestError, TrialError
from profiles.trials.pipeline import process_campaign
from profiles.trials.synth import write_campaign, write_csv
from profiles.trials.trial_data import read_csv


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_campaign(tmp_path_factory.mktemp("fmt"), ["bamboo-0"], 2, seed=8).parent


@pytest.fixture
def campaign(pristine: Path, tmp_path: Path) -> Path:
    shutil.copytree(pristine, tmp_path / "c")
    return tmp_path / "c"


def test_rising_edge_is_interpolated() -> None:
    t = np.arange(10) * 1e-3
    v = np.array([0, 0, 0, 1, 4, 5, 5, 0, 0, 0], dtype=float)
    assert rising_edge_s(t, v, 2.5) == pytest.approx(3.5e-3)
    assert rising_edge_s(t, np.zeros(10), 2.5) is None


def test_units_are_converted(campaign: Path) -> None:
    base = process_campaign(campaign / "manifest.toml").results
    for trial in ("bamboo-0-01", "bamboo-0-02"):
        f = campaign / "trials" / f"{trial}_force.csv"
        r = campaign / "trials" / f"{trial}_range.csv"
        ft, rt = read_csv(trial, f), read_csv(trial, r)
        for k in ("force_1_n", "force_2_n", "force_3_n"):
            ft[k] = ft[k] / 1000.0  # kN
        ft["time_s"] = ft["time_s"] * 1000.0  # ms
        rt["time_s"] = rt["time_s"] * 1000.0
        rt["distance_m"] = rt["distance_m"] * 1000.0  # mm
        write_csv(f, ft)
        write_csv(r, rt)
    m = campaign / "manifest.toml"
    text = m.read_text().replace('time = "s"', 'time = "ms"').replace('force = "N"', 'force = "kN"')
    text = text.replace('distance = "m"', 'distance = "mm"')
    lines = []
    for ln in text.splitlines():
        if ln.startswith("trigger_range_s"):
            ln = f"trigger_range_s = {1000.0 * float(ln.split('=')[1]):.6f}"
        lines.append(ln)
    m.write_text("\n".join(lines) + "\n")
    conv = process_campaign(m).results
    for a, b in zip(base, conv, strict=True):
        assert b.speed_mps == pytest.approx(a.speed_mps, rel=2e-3)
        assert b.f_max_n == pytest.approx(a.f_max_n, rel=1e-3)
        assert b.duration_s == pytest.approx(a.duration_s, abs=2e-4)


def test_range_trigger_from_a_column(campaign: Path) -> None:
    """Drop the manifest's trigger time; a TTL column in the range CSV aligns instead."""
    m = campaign / "manifest.toml"
    triggers = {}
    lines = []
    trial = None
    for ln in m.read_text().splitlines():
        if ln.startswith("id = "):
            trial = ln.split('"')[1]
        if ln.startswith("trigger_range_s"):
            triggers[trial] = float(ln.split("=")[1])
            continue
        lines.append(ln)
    m.write_text("\n".join(lines) + "\n")
    for trial, t0 in triggers.items():
        r = campaign / "trials" / f"{trial}_range.csv"
        tab = read_csv(trial, r)
        tab["trigger_v"] = np.where(tab["time_s"] >= t0, 5.0, 0.0)
        write_csv(r, tab)
    res = process_campaign(m).results
    assert [x.trial_id for x in res] == sorted(triggers)
    assert all(x.speed_mps > 2.5 for x in res)


def _shift_range_trigger(m: Path, shift_s: float) -> None:
    lines = []
    for ln in m.read_text().splitlines():
        if ln.startswith("trigger_range_s"):
            ln = f"trigger_range_s = {float(ln.split('=')[1]) + shift_s:.6f}"
        lines.append(ln)
    m.write_text("\n".join(lines) + "\n")


def test_misaligned_trigger_is_caught_or_visible(campaign: Path) -> None:
    """Alignment matters: 60 ms off, the approach window lands in the contact and the trial
    is refused (speed under 2.5 m/s), or the rebound window (0.15 s) does and EC_r falls
    well below the aligned trials'."""
    m = campaign / "manifest.toml"
    aligned = [r.ec_r for r in process_campaign(m).results]
    _shift_range_trigger(m, +0.06)
    with pytest.raises(TrialError, match=r"trial 'bamboo-0-01': impact rejected"):
        process_campaign(m)
    _shift_range_trigger(m, -0.12)
    shifted = [r.ec_r for r in process_campaign(m).results]
    assert all(s < 0.75 * a for s, a in zip(shifted, aligned, strict=True)), (shifted, aligned)


def test_manifest_pipeline_table_overrides_thresholds(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    m.write_text(m.read_text() + "\n[pipeline]\nforce_onset_n = 500.0\n")
    with pytest.raises(TrialError, match="500 N onset"):
        process_campaign(m)
    m.write_text(m.read_text().replace("force_onset_n = 500.0", "force_onset = 5.0"))
    with pytest.raises(ManifestError, match=r"pipeline\.force_onset: Extra inputs"):
        process_campaign(m)


def test_manifest_under_the_formats_first_name_still_loads(campaign: Path) -> None:
    m = campaign / "manifest.toml"
    text = m.read_text()
    assert 'format = "fleetsafe-trials/1"' in text
    m.write_text(text.replace('"fleetsafe-trials/1"', '"fleetsafe-bench/1"'))
    assert len(process_campaign(m).results) == 2
