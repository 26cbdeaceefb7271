"""Shared synthetic campaigns: one per paper row, small (4 trials), generated once."""

from __future__ import annotations

import pytest

from profiles.trials.paper_rows import ROWS
from tests.trials.campaigns import Synthetic, make_synthetic


@pytest.fixture(scope="session")
def paper_campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Synthetic]:
    root = tmp_path_factory.mktemp("paper_rows")
    return {key: make_synthetic(root / key, [key]) for key in ROWS}


@pytest.fixture(scope="session")
def means_campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Synthetic]:
    """Eight trials per row, every one at the row's means (spread 0): only sensor noise."""
    root = tmp_path_factory.mktemp("paper_means")
    return {key: make_synthetic(root / key, [key], trials=8, spread=0.0) for key in ROWS}
