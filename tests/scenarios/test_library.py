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
}


def test_the_library_holds_the_seven_scenarios() -> None:
    assert {p.name.removesuffix(".scenario.toml") for p in LIBRARY} == NAMES


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: p.name)
def test_builtin_scenario_holds(path: Path) -> None:
    result = run_file(path)
    assert result.outcomes, f"{path.name}: no expectation"
    result.assert_passed()


def test_two_supervisors_write_two_logs(tmp_path: Path) -> None:
    path = next(p for p in LIBRARY if p.name.startswith("two-supervisors"))
    result = run_file(path, tmp_path)
    assert sorted(p.parent.name for p in result.logs) == ["sup-a", "sup-b"]
