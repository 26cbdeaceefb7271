"""`fleetsafe bench NAME`: benchmarks that print figures.

Speed goals live here, never in timed test assertions. Each benchmark measures its baseline in
the same run and prints ratios, because these machines are noisy.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence

# name -> module exposing add_arguments(parser) and run(args) -> int
BENCHMARKS: dict[str, tuple[str, str]] = {
    "core": ("supervisor.core.bench", "decisions/s of the pure core, drones x persons"),
    "e2e": ("supervisor.service.bench", "command-to-limited-command latency and throughput"),
    "capacity": ("supervisor.service.bench_capacity", "fleet one supervisor sustains, and 2x it"),
    "loop": ("supervisor.service.bench_loop", "decision loop CPU per command, by batch size"),
    "record": ("replay.bench_record", "recording overhead, log size per drone-hour"),
    "audit": ("replay.bench_audit", "audit rate against plain MCAP iteration"),
    "trials": ("profiles.trials.benchmark", "impact trials processed per second, recovery errors"),
    "caps": ("profiles.card_bench", "wall time of one `fleetsafe caps` safety card"),
    "view": ("replay.bench_view", "fleetsafe view time against the log's duration"),
    "scale": ("supervisor.deploy.bench_scale", "fleet size served by 1, 2 and 3 shards"),
    "fanout": ("supervisor.service.bench_fanout", "bare zenoh relay fan-out by how it puts"),
    "floor": ("supervisor.service.bench_floor", "a minimal Python supervisor vs a relay, CPU"),
    "stops": ("supervisor.core.stops_bench", "active operator stops laid over a decision"),
    "scenario": ("replay.scenarios.bench", "a generated 60 s 20-drone scenario against real time"),
}


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> None:
    """Every benchmark's subcommand; only the one named in `argv` (the words after `bench`) is
    imported and given its arguments, as `fleetsafe` itself imports only the command it runs:
    importing them all (scipy, rerun, the trials pipeline) took ~3 s before any benchmark
    started. When `argv` names none (or is not given), every benchmark is imported, so the
    parser parses any of them."""
    words = list(argv or ())
    after = words[words.index("bench") + 1 :] if "bench" in words else []
    chosen = next((w for w in after if not w.startswith("-")), None)
    sub = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name, (mod_name, help_text) in BENCHMARKS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_bench_module=mod_name)
        if chosen is not None and name != chosen:
            continue
        try:
            importlib.import_module(mod_name).add_arguments(p)
        except ModuleNotFoundError as exc:
            if exc.name != mod_name:  # a real missing dependency inside the module: say so
                raise
            p.set_defaults(_bench_missing=True)


def run(args: argparse.Namespace) -> int:
    if getattr(args, "_bench_missing", False):
        print(f"benchmark {args.bench!r} is not available in this build")
        return 2
    return int(importlib.import_module(args._bench_module).run(args) or 0)
