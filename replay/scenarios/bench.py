"""`fleetsafe bench scenario`: a generated 60 s, 20-drone scenario against real time.

Prints the wall and CPU time of running it in-process (simulated fleet, detector, core, the
decision series; no log unless `--record`), the ratio of simulated to wall time (the goal is
at least 30x), the CPU time per decision row, and the share of it spent in the core's `decide`
(measured in the same run), so a slow box shows as a slow core, not as a slow runner.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from replay.scenarios import simulate
from replay.scenarios.loading import resolve
from replay.scenarios.model import Scenario
from supervisor.arguments import number_in


def bench_scenario(drones: int, duration_s: float, rate_hz: float) -> Scenario:
    """The crowded hall: `drones` in lanes 0.7 m apart flying the length of the warehouse and
    back, four people crossing the lanes, one detector at 10 Hz."""
    return Scenario.model_validate(
        {
            "format": "fleetsafe-scenario/1",
            "name": "bench-hall",
            "seed": 1,
            "duration_s": duration_s,
            "rate_hz": rate_hz,
            "policy": "warehouse-altitude",
            "drones": [
                {
                    "id": "d",
                    "count": drones,
                    "start_m": [8.0, 1.0, 1.3],
                    "spacing_m": [0.0, 14.0 / max(1, drones), 0.0],
                    "waypoints_m": [[28.0, 1.0, 1.3]],
                    "cruise_mps": 4.0,
                }
            ],
            "people": [
                {"id": f"p{k}", "path_m": [[12.0 + 4 * k, 1.0], [12.0 + 4 * k, 15.0]]}
                for k in range(4)
            ],
            "sources": [{"id": "cam", "rate_hz": 10.0}],
        }
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--drones",
        type=number_in(1, 10_000, integer=True),
        default=20,
        help="drones in the hall, in lanes across it",
    )
    parser.add_argument(
        "--duration-s", type=number_in(0.1, 3600.0), default=60.0, help="simulated seconds"
    )
    parser.add_argument(
        "--rate-hz", type=number_in(1.0, 1000.0), default=50.0, help="decisions per second"
    )
    parser.add_argument(
        "--repeat",
        type=number_in(1, 100, integer=True),
        default=3,
        help="runs; the best ratio is reported",
    )
    parser.add_argument("--record", action="store_true", help="also write the MCAP log")


def run(args: argparse.Namespace) -> int:
    sc = bench_scenario(int(args.drones), float(args.duration_s), float(args.rate_hz))
    res = resolve(sc)
    core_s = [0.0]
    decide = simulate.decide

    def timed(*a: Any, **k: Any) -> Any:
        t = time.process_time()
        try:
            return decide(*a, **k)
        finally:
            core_s[0] += time.process_time() - t

    print(
        f"scenario: {sc.duration_s:g} s, {args.drones} drones, 4 people, {sc.rate_hz:g} Hz "
        f"decisions{', recorded' if args.record else ''}"
    )
    best = None
    simulate.decide = timed
    try:
        for k in range(int(args.repeat)):
            core_s[0] = 0.0
            with tempfile.TemporaryDirectory() as tmp:
                w, c = time.perf_counter(), time.process_time()
                out = simulate.run_generated(res, Path(tmp) if args.record else None)
                wall, cpu = time.perf_counter() - w, time.process_time() - c
            rows = len(out.series)
            ratio = sc.duration_s / wall
            print(
                f"run {k + 1}: wall {wall:.2f} s, cpu {cpu:.2f} s, {ratio:.1f}x real time "
                f"({sc.duration_s / cpu:.1f}x per cpu second), "
                f"{cpu / rows * 1e6:.1f} us cpu per decision row ({rows} rows), "
                f"core decide {core_s[0] / cpu:.0%} of cpu"
            )
            best = ratio if best is None else max(best, ratio)
    finally:
        simulate.decide = decide
    print(f"best: {best:.1f}x real time (goal: >= 30x)")
    return 0
