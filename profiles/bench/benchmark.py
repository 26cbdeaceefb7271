"""`fleetsafe bench trials`: bench trials processed per second, and recovery errors.

Synthesizes `--trials` trials of each `--config` (default: the paper's five rows) in a
temporary directory, then times, best of `--repeat` rounds:
- load:    CSV parsing and Stage 1 checks (`load_trial`);
- process: Stages 2–4 on loaded trials (`process_trial`);
- build:   `process_campaign` + `build_profile`, manifest to profile.
It also prints, per configuration, the worst error of the recovered values against the
synthesizer's truth. Figures only: nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

from profiles.bench.build import build_profile
from profiles.bench.manifest import load_manifest
from profiles.bench.paper_rows import ROWS
from profiles.bench.params import PipelineParams
from profiles.bench.pipeline import TrialResult, process_campaign, process_trial
from profiles.bench.synth import write_campaign
from profiles.bench.trial_data import load_trial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=8, help="trials per configuration")
    parser.add_argument(
        "--config",
        action="append",
        choices=sorted(ROWS),
        help="paper row, repeatable (default: all five)",
    )
    parser.add_argument("--repeat", type=int, default=3, help="timed rounds; best is reported")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the trials")


def _best(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def recovery_errors(results: tuple[TrialResult, ...], truth: dict[str, dict]) -> dict[str, float]:
    """Worst error per quantity: relative for v_i, F_max, J; ms for Δt; points for EC_r."""
    worst = {"v_i %": 0.0, "F_max %": 0.0, "J %": 0.0, "Δt ms": 0.0, "EC_r pp": 0.0}
    for r in results:
        t = truth[r.trial_id]
        errs = {
            "v_i %": 100 * abs(r.speed_mps / t["speed_mps"] - 1),
            "F_max %": 100 * abs(r.f_max_n / t["f_max_n"] - 1),
            "J %": 100 * abs(r.impulse_ns / t["impulse_ns"] - 1),
            "Δt ms": 1e3 * abs(r.duration_s - t["duration_s"]),
            "EC_r pp": 100 * abs(r.ec_r - t["ec_r"]),
        }
        worst = {k: max(worst[k], v) for k, v in errs.items()}
    return worst


def time_campaign(path: Path, params: PipelineParams, repeat: int) -> tuple[float, float, float]:
    """Seconds for (load, process, manifest -> profile) of every trial of a campaign."""
    manifest = load_manifest(path)
    mass, base, entries = manifest.airframe.mass_kg, path.parent, manifest.trials
    data = [load_trial(manifest, e, base, params) for e in entries]
    return (
        _best(lambda: [load_trial(manifest, e, base, params) for e in entries], repeat),
        _best(lambda: [process_trial(d, mass, params) for d in data], repeat),
        _best(lambda: build_profile(process_campaign(path, params)), repeat),
    )


def run(args: argparse.Namespace) -> int:
    configs = args.config or list(ROWS)
    params = PipelineParams()
    rates, errors = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for key in configs:
            path = write_campaign(Path(tmp) / key, [key], args.trials, args.seed)
            rates.append(time_campaign(path, params, args.repeat))
            base = path.parent
            with (base / "truth.toml").open("rb") as fh:
                truth = tomllib.load(fh)["trials"]
            errors[key] = recovery_errors(process_campaign(path, params).results, truth)
    n = args.trials * len(configs)
    print(
        f"bench trials: {n} synthetic trials ({args.trials} x {', '.join(configs)}), "
        f"6250 Hz x 3 load cells + 1000 Hz rangefinder, best of {args.repeat}"
    )
    names = ("load (CSV + Stage 1)", "process (Stages 2-4)", "manifest -> profile")
    for i, name in enumerate(names):
        total = sum(r[i] for r in rates)
        print(f"  {name:<22} {n / total:8.1f} trials/s   {1e3 * total / n:7.2f} ms/trial")
    print("recovery, worst |error| per configuration:")
    cols = list(next(iter(errors.values())))
    print("  " + f"{'config':<10}" + "".join(f"{c:>10}" for c in cols))
    for key, e in errors.items():
        print("  " + f"{key:<10}" + "".join(f"{e[c]:10.2f}" for c in cols))
    return 0
