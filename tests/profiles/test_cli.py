"""`fleetsafe caps` and `fleetsafe profiles`, run as a user would (in a subprocess)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from profiles.card import render_card
from profiles.listing import render_listing
from profiles.loading import (
    list_airframes,
    list_policies,
    load_airframe_with_hash,
    load_body_regions_with_hash,
    load_policy_with_hash,
)

REPO = Path(__file__).resolve().parents[2]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "supervisor.cli", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _region_line(card: str, region: str, tilt: str = "0") -> list[str]:
    section = card.split(f"impact model tilt {tilt}°", 1)[1]
    line = next(ln for ln in section.splitlines() if re.match(rf"^ [ >] {region} ", ln))
    return line.split()  # the policy's fixed region starts with a ">" column


def test_caps_paper_example_subprocess() -> None:
    out = _cli("caps", "--profile", "cognifly-carbon", "--policy", "paper-validation")
    assert out.returncode == 0, out.stderr
    card = out.stdout
    assert "S(v_max) = 8.40 m" in card  # the paper's S ≈ 8.4 m
    # "> chest 140.0 <bench avg> <flags> ( <bench peak> <flags> ) <iso> [*] <min> <binding>"
    cols = _region_line(card, "chest")
    assert cols[:3] == [">", "chest", "140.0"]
    assert cols[3] == "8.00" and "N" in cols[4]  # average: never reached below v_max
    assert cols[6] == "2.81" and "E" in cols[7]  # peak: elastic, below the trials' speeds
    assert cols[9] == "1.71"  # ISO transient model, by hand 1.70977
    assert cols[-1] == "bench"  # the paper's policy uses the bench model


def test_caps_defaults_and_speed_table() -> None:
    out = _cli("caps", "--speed-table")
    assert out.returncode == 0, out.stderr
    assert "cognifly-carbon" in out.stdout and "policy    default" in out.stdout
    assert "Predicted force against speed, tilt 45°" in out.stdout
    # default policy: min of bench peak and iso; the face is the tightest region
    cols = _region_line(out.stdout, "face")
    assert cols[-1] == "iso" and cols[-2] == "0.46"  # clamped: 65 / sqrt(0.27 · 75 000)


def test_caps_bad_profile_path_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.toml"
    bad.write_text('id = "x"\nmass_kg = -1\n', encoding="utf-8")
    out = _cli("caps", "--profile", str(bad))
    assert out.returncode == 2
    assert str(bad) in out.stderr and "mass_kg" in out.stderr


def test_profiles_subprocess() -> None:
    out = _cli("profiles")
    assert out.returncode == 0, out.stderr
    for airframe_id in list_airframes():
        assert airframe_id in out.stdout
    for policy_id in list_policies():
        assert policy_id in out.stdout
    line = next(ln for ln in out.stdout.splitlines() if ln.split()[:1] == ["cognifly-carbon"])
    assert line.split()[-2:] == ["0,", "45"] and "0.270" in line


def test_render_listing_with_hashes() -> None:
    text = render_listing(hashes=True)
    assert load_airframe_with_hash("dji-avata").sha256 in text


def test_card_warehouse_zones_and_human_term() -> None:
    reg = load_body_regions_with_hash()
    card = render_card(
        load_airframe_with_hash("dji-avata"),
        load_policy_with_hash("warehouse-altitude"),
        reg,
        distances=[2.0, 5.0],
    )
    assert "+ v_h·(T_q + v/a)" in card
    assert "packing-station: no-fly" in card and "main-aisle: limit 1.5 m/s" in card
    # S(8) = 0.8 + 6.4 + 1.2 + 1.6·(0.1 + 8/15) = 9.413 m
    assert "S(v_max) = 9.41 m" in card
    # F* = 140 / 1.25 = 112 N on the chest
    assert _region_line(card, "chest")[:2] == ["chest", "112.0"]
