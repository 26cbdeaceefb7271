"""Shared fixtures: small logs recorded from the synthetic fleet with a ManualClock."""

from __future__ import annotations

from pathlib import Path

import pytest

from replay.scenario import ScenarioSpec, record_scenario

SCENARIO = Path(__file__).parents[1] / "data" / "scenario.mcap"
START_NS = 1_765_600_000_000_000_000


@pytest.fixture(scope="session")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 s, 2 drones, with the pose-dropout and rejected-command faults off (they start later)."""
    out = tmp_path_factory.mktemp("small")
    return record_scenario(out, ScenarioSpec(n_drones=2), 3.0, START_NS)
