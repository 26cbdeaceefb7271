"""The shipped scenario library: every expectation holds today, and it ships as package data."""

from __future__ import annotations

from pathlib import Path

import pytest

from replay.scenarios.cli import builtin_paths
from replay.scenarios.runner import run_file

LIBRARY = builtin_paths()
NAMES = {
    "paper-validation",
    "crowded-aisle",
    "detector-freeze",
    "pose-dropout",
    "head-height",
    "no-fly-zone",
    "two-supervisors",
    "crossing-traffic-speed",
    "crossing-traffic-closing",
}


def test_the_library_holds_its_nine_scenarios() -> None:
    assert {p.name.removesuffix(".scenario.toml") for p in LIBRARY} == NAMES


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: p.name)
def test_builtin_scenario_holds(path: Path) -> None:
    result = run_file(path)
    assert result.outcomes, f"{path.name}: no expectation"
    result.assert_passed()


def test_crossing_traffic_keeps_more_throughput_under_the_closing_model() -> None:
    """The same scene under both separation models (issue 16): the closing model passes the
    same safety checks and keeps more of the ungoverned throughput."""
    ratios = {}
    for model in ("speed", "closing"):
        (path,) = [p for p in LIBRARY if p.name == f"crossing-traffic-{model}.scenario.toml"]
        result = run_file(path)
        result.assert_passed()
        (o,) = [o for o in result.outcomes if o.check == "throughput_ratio"]
        ratios[model] = float(o.value)
    assert ratios["closing"] > ratios["speed"], ratios


def test_two_supervisors_write_two_logs(tmp_path: Path) -> None:
    path = next(p for p in LIBRARY if p.name.startswith("two-supervisors"))
    result = run_file(path, tmp_path)
    assert sorted(p.parent.name for p in result.logs) == ["sup-a", "sup-b"]


def test_two_supervisors_logs_judged_together(tmp_path: Path) -> None:
    """Both shards' logs as one recorded scenario: re-decided, the same checks hold."""
    from replay.scenarios import Scenario, run_scenario

    path = next(p for p in LIBRARY if p.name.startswith("two-supervisors"))
    logs = run_file(path, tmp_path).logs
    checks = [
        {"check": "force_cap_after_source_silent", "source": "cam"},
        {"check": "cap_respected"},
        {"check": "force_limit"},
    ]
    sc = Scenario.build(name="shards", log={"paths": [str(p) for p in logs]}, expect=checks)
    result = run_scenario(sc)
    result.assert_passed()
    assert len(result.series.drone_ids) == 6
