"""`fleetsafe test PATH... [--junit FILE] [--builtin]`: run scenario files, judge them.

PATH is a `*.scenario.toml` file or a folder searched for them. Prints a table (scenario,
check, value, threshold, verdict) and the failed checks' messages. Exit 0 when every check
passes, 1 when one fails or a scenario cannot be run, 2 on bad arguments or when no scenario
is found (nothing run is never "passed").
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

from replay.scenarios.loading import SUFFIX, ScenarioError, load_resolved
from replay.scenarios.runner import ScenarioResult, run_resolved
from supervisor.arguments import UsageError, output_dir, output_file


def builtin_paths() -> list[Path]:
    """The shipped scenario library (package data of replay.scenarios)."""
    folder = resources.files("replay.scenarios").joinpath("library")
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(SUFFIX))


def scenario_path(text: str) -> Path:
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{path}: no such file or folder")
    if path.is_file() and not path.name.endswith(SUFFIX):
        raise argparse.ArgumentTypeError(f"{path}: not a scenario file (*{SUFFIX})")
    return path


def collect(paths: list[Path]) -> list[Path]:
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            found = sorted(p.rglob(f"*{SUFFIX}"))
            if not found:
                raise UsageError(f"{p}: no *{SUFFIX} file in this folder (or below it)")
            out.extend(found)
        else:
            out.append(p)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "paths",
        nargs="*",
        type=scenario_path,
        metavar="PATH",
        help=f"*{SUFFIX} files, or folders holding them",
    )
    parser.add_argument(
        "--builtin", action="store_true", help="also run the shipped scenario library"
    )
    parser.add_argument(
        "--junit", type=output_file, metavar="FILE", help="write JUnit XML here (for CI)"
    )
    parser.add_argument(
        "--record",
        type=output_dir,
        metavar="DIR",
        help="write each generated scenario's MCAP log under DIR/<name>/",
    )


def table(results: list[ScenarioResult]) -> list[str]:
    rows = [("scenario", "check", "value", "threshold", "verdict")]
    for r in results:
        for o in r.outcomes:
            rows.append((r.name, o.name, o.value, o.threshold, "pass" if o.passed else "FAIL"))
    widths = [min(48, max(len(row[k]) for row in rows)) for k in range(5)]
    return [
        "  ".join(c[:48].ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
        for row in rows
    ]


def run(args: argparse.Namespace) -> int:
    paths = collect(list(args.paths)) + (builtin_paths() if args.builtin else [])
    if not paths:
        raise UsageError("no scenario given: name *.scenario.toml files or folders, or --builtin")
    results: list[ScenarioResult] = []
    errors: dict[str, str] = {}
    used: set[Path] = set()
    for p in paths:
        try:
            res = load_resolved(p)
            rec = None
            if args.record is not None:  # one folder per scenario, even when names repeat
                rec = args.record / res.scenario.name
                k = 2
                while rec in used:
                    rec, k = args.record / f"{res.scenario.name}-{k}", k + 1
                used.add(rec)
            results.append(run_resolved(res, rec))
        except (ScenarioError, UsageError) as exc:
            errors[str(p)] = str(exc)
    for line in table(results):
        print(line)
    for r in results:
        for o in r.outcomes:
            if not o.passed:
                print(f"FAILED {r.origin}: {o.message}")
    for origin, why in errors.items():
        print(f"ERROR {origin}: {why}")
    n = sum(len(r.outcomes) for r in results)
    failed = sum(not o.passed for r in results for o in r.outcomes)
    print(
        f"{len(results)} scenarios, {n} checks: {n - failed} passed, {failed} failed"
        + (f", {len(errors)} scenarios could not run" if errors else "")
    )
    if args.junit is not None:
        from replay.scenarios.junit import junit_xml

        data = junit_xml(results, errors)
        if str(args.junit) == "-":
            print(data.decode())
        else:
            args.junit.write_bytes(data)
    return 1 if failed or errors else 0
