"""`fleetsafe bench trials`: bench trials processed per second (figures only, no assertions).

Synthesizes a campaign in a temporary directory, then times, over `--repeat` rounds:
- load:    CSV parsing and Stage 1 checks (`load_trial`);
- process: Stages 2–4 on loaded trials (`process_trial`);
- build:   the whole `process_campaign` + `build_profile` from the manifest.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from profiles.bench.build import build_profile
from profiles.bench.manifest import load_manifest
from profiles.bench.paper_rows import ROWS
from profiles.bench.params import PipelineParams
from profiles.bench.pipeline import process_campaign, process_trial
from profiles.bench.synth import write_campaign
from profiles.bench.trial_data import load_trial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=20, help="trials in the campaign")
    parser.add_argument("--config", choices=sorted(ROWS), default="carbon-0")
    parser.add_argument("--repeat", type=int, default=3, help="timed rounds; best is reported")
    parser.add_argument("--seed", type=int, default=0)


def _best(fn: object, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        best = min(best, time.perf_counter() - t0)
    return best


def run(args: argparse.Namespace) -> int:
    params = PipelineParams()
    with tempfile.TemporaryDirectory() as tmp:
        path = write_campaign(Path(tmp), [args.config], args.trials, args.seed)
        manifest = load_manifest(path)
        entries = manifest.trials
        mass = manifest.airframe.mass_kg
        data = [load_trial(manifest, e, path.parent, params) for e in entries]
        n_force = sum(d.force_time_s.size for d in data) / len(data)
        t_load = _best(
            lambda: [load_trial(manifest, e, path.parent, params) for e in entries], args.repeat
        )
        t_proc = _best(lambda: [process_trial(d, mass, params) for d in data], args.repeat)
        t_all = _best(lambda: build_profile(process_campaign(path, params)), args.repeat)
    n = len(entries)
    print(
        f"bench trials: {n} synthetic {args.config} trials, {n_force:.0f} force samples "
        f"(6250 Hz x 3 cells) each, best of {args.repeat}"
    )
    for name, t in (
        ("load (CSV + Stage 1)", t_load),
        ("process (Stages 2-4)", t_proc),
        ("manifest -> profile", t_all),
    ):
        print(f"  {name:<22} {n / t:8.1f} trials/s   {1e3 * t / n:7.2f} ms/trial")
    return 0
