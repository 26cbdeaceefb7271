"""`fleetsafe profile synth|build` and `fleetsafe bench trials` through the real dispatcher."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from profiles.models import AirframeProfile
from supervisor.cli import main


def test_synth_then_build_with_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    camp = tmp_path / "camp"
    assert (
        main(["profile", "synth", str(camp), "--config", "avata-0", "--trials", "3", "--seed", "4"])
        == 0
    )
    assert (camp / "manifest.toml").is_file() and (camp / "truth.toml").is_file()
    assert len(list((camp / "trials").glob("*.csv"))) == 6
    out = tmp_path / "avata.toml"
    rc = main(
        [
            "profile",
            "build",
            str(camp / "manifest.toml"),
            "-o",
            str(out),
            "--report",
            str(tmp_path / "rep"),
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0
    assert "dji-avata-0°" in text and "F_max (N)" in text and "±" in text
    with out.open("rb") as fh:
        prof = AirframeProfile.model_validate(tomllib.load(fh))
    assert prof.id == "dji-avata" and prof.impact_models[0].n_trials == 3
    html = (tmp_path / "rep" / "report.html").read_text()
    assert html.count("<svg") == 2 + 3 * 3  # two fit plots, three plots per trial
    assert "contact window" in html and "prediction bound" in html


def test_build_conservative_and_default_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    camp = tmp_path / "c"
    assert main(["profile", "synth", str(camp), "--config", "carbon-0", "--trials", "3"]) == 0
    assert main(["profile", "build", str(camp / "manifest.toml"), "--conservative"]) == 0
    assert "conservative bounds" in capsys.readouterr().out
    with (camp / "cognifly-carbon.toml").open("rb") as fh:
        doc = tomllib.load(fh)
    assert "prediction bounds" in doc["impact_models"][0]["provenance"]["notes"]


def test_build_error_exits_2_naming_the_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "m.toml"
    bad.write_text('date = "2026-01-01"\n[airframe]\nid = "Bad Id"\n')
    assert main(["profile", "build", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: airframe.id" in err and "trials" in err


def test_bench_trials_prints_rates(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "trials", "--trials", "2", "--repeat", "1"]) == 0
    assert "trials/s" in capsys.readouterr().out
