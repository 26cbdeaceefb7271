"""Shared synthetic campaigns: one per paper row, small (4 trials), generated once."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from profiles.bench.paper_rows import ROWS
from profiles.bench.pipeline import Campaign, process_campaign
from profiles.bench.synth import write_campaign

SEED = 11


@dataclass(frozen=True)
class Synthetic:
    manifest: Path
    truth: dict[str, dict[str, float | list[int]]]
    campaign: Campaign


def make_synthetic(
    outdir: Path, configs: list[str], trials: int = 4, seed: int = SEED, **kw: object
) -> Synthetic:
    path = write_campaign(outdir, configs, trials, seed, **kw)  # type: ignore[arg-type]
    with (outdir / "truth.toml").open("rb") as fh:
        truth = tomllib.load(fh)["trials"]
    return Synthetic(path, truth, process_campaign(path))


@pytest.fixture(scope="session")
def paper_campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Synthetic]:
    root = tmp_path_factory.mktemp("paper_rows")
    return {key: make_synthetic(root / key, [key]) for key in ROWS}
