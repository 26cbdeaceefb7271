"""What-if replay: logged inputs reproduce the log; a stricter policy never raises a cap;
`--against` compares two logs row by row; the report's three renderings."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import tomli_w

from profiles.loading import load_policy
from replay.whatif import Overrides, Row, run_what_if
from replay.whatif_report import WhatIfReport

REPO = Path(__file__).resolve().parents[2]
LOG = REPO / "tests" / "data" / "scenario.mcap"
POLICIES = REPO / "profiles" / "data" / "policies"
CARBON = REPO / "profiles" / "data" / "airframes" / "cognifly-carbon.toml"


def _fleetsafe(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "supervisor.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def _rows(ov: Overrides) -> list[Row]:
    rows: list[Row] = []
    run_what_if([LOG], ov, rows.append)
    return rows


def test_logged_policy_reproduces_the_log_exactly() -> None:
    report = WhatIfReport()
    rows = _rows(Overrides(policy=load_policy("warehouse-altitude")))
    for r in rows:
        report.on_row(r)
    rep = report.report()
    assert rep["rows"] == len(rows) > 1000 and rep["not_redecided"] == 0
    assert rep["fleet"]["cap_changed"] == 0 and rep["fleet"]["output_changed"] == 0
    assert rep["largest_changes"] == []
    for r in rows:
        assert r.batch is not None
        assert float(r.batch.cap_mps[r.i]) == r.logged.cap_mps
        assert r.batch.reason(r.i) == r.logged.reason


def _stricter(tmp_path: Path) -> Path:
    doc = tomllib.loads((POLICIES / "warehouse-altitude.toml").read_text())
    doc.update(
        id="stricter", safety_factor=2.0, margin_m=2.0, response_latency_s=0.2, human_speed_mps=2.0
    )
    for z in doc["zones"]:
        if z.get("speed_limit_mps"):
            z["speed_limit_mps"] = z["speed_limit_mps"] * 0.5
    path = tmp_path / "stricter.toml"
    path.write_bytes(tomli_w.dumps(doc).encode())
    return path


def test_a_stricter_policy_never_yields_a_higher_cap(tmp_path: Path) -> None:
    rows = _rows(Overrides(policy=load_policy(_stricter(tmp_path))))
    lower = 0
    for r in rows:
        assert r.batch is not None
        after = float(r.batch.cap_mps[r.i])
        assert after <= r.logged.cap_mps, (r.logged.drone_id, r.logged.stamp_ns)
        lower += after < r.logged.cap_mps
    assert lower > len(rows) // 10  # the change did something


def test_heavier_airframe_lowers_force_caps(tmp_path: Path) -> None:
    doc = tomllib.loads(CARBON.read_text())
    doc["mass_kg"] = doc["mass_kg"] * 2.0
    heavy = tmp_path / "heavy.toml"
    heavy.write_bytes(tomli_w.dumps(doc).encode())
    r = _fleetsafe(
        "replay",
        str(LOG),
        "--airframe",
        f"cognifly-carbon={heavy}",
        "--json",
        str(tmp_path / "r.json"),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["fleet"]["cap_changed"] > 0 and not rep["fleet"]["cap_higher_anywhere"]
    forces = rep["fleet"]["contact_force_by_region"]
    assert forces and all(e["after"]["limit_n"] == e["before"]["limit_n"] for e in forces.values())


def test_cli_report_json_html_and_against(tmp_path: Path) -> None:
    out_json, out_html = tmp_path / "w.json", tmp_path / "w.html"
    r = _fleetsafe(
        "replay",
        str(LOG),
        "--policy",
        "default",
        "--json",
        str(out_json),
        "--html",
        str(out_html),
        "--below",
        "1,2",
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "what-if: policy warehouse-altitude -> default" in r.stdout
    assert "largest changes:" in r.stdout and "(fleet)" in r.stdout
    rep = json.loads(out_json.read_text())
    assert set(rep["fleet"]["time_below_s"]) == {"1", "2"}
    assert set(rep["by_drone"]) == {"d00", "d01", "d02"}
    assert rep["fleet"]["distance_m"]["commanded"] > 0
    page = out_html.read_text()
    assert page.startswith("<!doctype html>") and "Largest changes" in page
    # the log against itself: every row identical; against a log under another policy: not
    same = _fleetsafe("replay", str(LOG), "--against", str(LOG))
    assert same.returncode == 0 and " 0 different" in same.stdout, same.stdout
    changed = _fleetsafe("replay", str(LOG), "--policy", "default", "--against", str(LOG))
    assert changed.returncode == 1 and "different" in changed.stdout, changed.stdout


def test_config_override(tmp_path: Path) -> None:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(
        'policy = "default"\n'
        '[[drones]]\nid = "d00"\nairframe = "cognifly-carbon"\n'
        "[timeouts]\npose_s = 0.1\n"
    )
    r = _fleetsafe("replay", str(LOG), "--config", str(fleet), "--json", "-")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)  # nothing but the JSON on stdout
    assert rep["policy"] == {"before": "warehouse-altitude", "after": "default"}
    assert rep["fleet"]["cap_changed"] > 0
