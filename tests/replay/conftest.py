"""Shared fixtures: small logs recorded from the synthetic fleet with a ManualClock."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from replay.scenario import ScenarioSpec, record_scenario

SCENARIO = Path(__file__).parents[1] / "data" / "scenario.mcap"
START_NS = 1_765_600_000_000_000_000


@pytest.fixture(scope="session")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 s, 2 drones, with the pose-dropout and rejected-command faults off (they start later)."""
    out = tmp_path_factory.mktemp("small")
    return record_scenario(out, ScenarioSpec(n_drones=2), 3.0, START_NS)


def audit_cli(path: Path, processes: str) -> tuple[int, dict[str, Any]]:
    """`fleetsafe audit PATH --processes N --json -` in a fresh process: (exit code, report)."""
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "audit", str(path), "--processes", processes,
         "--json", "-", "--progress", "off"],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert f"audited in {processes} process" in out.stdout, out.stderr
    return out.returncode, json.loads(out.stdout[out.stdout.index("{") :].rsplit("}", 1)[0] + "}")
