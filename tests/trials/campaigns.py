"""Synthetic campaigns for the tests: write one, read its truth, process it."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from profiles.trials.pipeline import Campaign, process_campaign
from profiles.trials.synth import write_campaign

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
