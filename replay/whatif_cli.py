"""`fleetsafe replay LOG... --policy P --airframe ID=PATH --regions FILE --config FLEET
[--against GOLDEN.mcap] [--json FILE] [--html FILE]`: the what-if replay's options and run.

Without any of these, `fleetsafe replay` diffs the log against itself (replay.rerun_core).
With overrides it re-decides every logged instant under them and prints the diff report
(`replay.whatif_report`); exit 0. With `--against`, the decisions (re-decided when overrides
are given, else as logged) are compared row by row with GOLDEN's; exit 1 when any differs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from profiles.loading import load_airframe, load_body_regions, load_policy
from replay.compare import FIELDS, LOGGED_FIELDS, batch_rows
from replay.evidence import EXIT_NO_EVIDENCE
from replay.scenarios.golden import read_logged_rows
from replay.whatif import Overrides, Row, run_what_if
from replay.whatif_report import WhatIfReport, html_page, text_lines
from supervisor.arguments import (
    Flatten,
    UsageError,
    comma_list,
    input_file,
    mcap_file,
    number_in,
    output_file,
)

BELOW_MPS = (0.5, 1.0, 2.0)


def airframe_override(text: str) -> tuple[str, Path]:
    frame_id, sep, path = text.partition("=")
    if not sep or not frame_id or not path:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected ID=PATH, e.g. cognifly-carbon=my.toml"
        )
    return frame_id, input_file(path)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("what-if (re-decide under changed inputs; logged ones default)")
    g.add_argument("--policy", metavar="P", help="policy id or TOML path")
    g.add_argument(
        "--airframe",
        action="append",
        type=airframe_override,
        default=[],
        metavar="ID=PATH",
        help="drones logged with airframe ID fly PATH's profile",
    )
    g.add_argument("--regions", type=input_file, metavar="FILE", help="body-region table")
    g.add_argument(
        "--config",
        type=input_file,
        metavar="FLEET",
        help="fleet config: its policy, drones' airframes, timeouts, sources",
    )
    g.add_argument(
        "--against",
        type=mcap_file,
        metavar="GOLDEN",
        help="compare decisions row by row with this log's",
    )
    g.add_argument("--json", type=output_file, metavar="FILE", help="write the report as JSON")
    g.add_argument("--html", type=output_file, metavar="FILE", help="write the report as HTML")
    g.add_argument(
        "--below",
        type=comma_list(number_in(0.0, 100.0)),
        nargs="+",
        action=Flatten,
        metavar="MPS",
        help="comma-separated speeds: report time spent limited below each (default: 0.5,1,2)",
    )


def wanted(args: argparse.Namespace) -> bool:
    return any(
        (args.policy, args.airframe, args.regions, args.config, args.against, args.json, args.html)
    )


def overrides(args: argparse.Namespace) -> Overrides:
    from supervisor.service.config import load_config

    regions = load_body_regions(args.regions) if args.regions is not None else None
    policy = load_policy(args.policy, regions) if args.policy is not None else None
    frames = {}
    for frame_id, path in args.airframe:
        if frame_id in frames:
            raise UsageError(f"--airframe: {frame_id} given twice")
        frames[frame_id] = load_airframe(path)
    config = load_config(args.config) if args.config is not None else None
    base = args.config.parent if args.config is not None else Path(".")
    return Overrides(policy, frames, regions, config, base)


def _against(rows: dict[tuple[str, int], tuple[Any, ...]], golden_path: Path) -> dict[str, Any]:
    golden = read_logged_rows([golden_path])
    diffs = []
    same = 0
    for key in sorted(set(rows) & set(golden), key=lambda k: (k[1], k[0])):
        a, b = rows[key], golden[key]
        if a == b:
            same += 1
            continue
        names = [n for n, x, y in zip(FIELDS, a, b, strict=True) if x != y and x == x]
        if not names:  # NaN against NaN only
            same += 1
            continue
        diffs.append(
            {
                "drone": key[0],
                "t_ns": key[1],
                "fields": {n: [a[FIELDS.index(n)], b[FIELDS.index(n)]] for n in names},
            }
        )
    return {
        "golden": str(golden_path),
        "compared": same + len(diffs),
        "identical": same,
        "different": len(diffs),
        "only_in_log": len(set(rows) - set(golden)),
        "only_in_golden": len(set(golden) - set(rows)),
        "differences": diffs[:20],
    }


def run(args: argparse.Namespace) -> int:
    ov = overrides(args)
    below = tuple(float(v) for v in (args.below or BELOW_MPS))
    report = WhatIfReport(below_mps=below, top=int(args.show))
    rows: dict[tuple[str, int], tuple[Any, ...]] = {}
    start: list[int] = []

    def on_row(r: Row) -> None:
        if not start:
            start.append(int(r.logged.stamp_ns))
        report.on_row(r)
        if args.against is not None:
            key = (r.logged.drone_id, int(r.logged.stamp_ns))
            if ov.empty or r.batch is None:
                rows[key] = LOGGED_FIELDS(r.logged)
            else:
                rows[key] = batch_rows(r.batch)[r.i]

    paths = [mcap_file(str(p)) for p in args.logs]
    v = run_what_if(paths, ov, on_row)
    rep = report.report()
    if args.against is not None:
        rep["against"] = _against(rows, args.against)
    for e in v.errors:
        print(f"error: {e}")
    if rep["rows"] == 0:
        print("NO-EVIDENCE: no decision in the logs given")
        return EXIT_NO_EVIDENCE
    to_stdout = "-" in (str(args.json), str(args.html))  # then only that goes to stdout
    for line in [] if to_stdout else text_lines(rep, start[0] if start else 0):
        print(line)
    if "against" in rep and not to_stdout:
        a = rep["against"]
        print(
            f"against {a['golden']}: {a['compared']} rows compared, {a['identical']} identical, "
            f"{a['different']} different, {a['only_in_log']} only in the log, "
            f"{a['only_in_golden']} only in the golden log"
        )
        for d in a["differences"][: args.show]:
            fields = ", ".join(f"{k}: {x!r} != golden {y!r}" for k, (x, y) in d["fields"].items())
            print(f"  {d['t_ns']} {d['drone']}: {fields}")
    if args.json is not None:
        text = json.dumps(rep, indent=2, default=str)
        print(text) if str(args.json) == "-" else args.json.write_text(text + "\n")
    if args.html is not None:
        page = html_page(
            rep, f"what-if replay of {', '.join(p.name for p in paths)}", start[0] if start else 0
        )
        print(page) if str(args.html) == "-" else args.html.write_text(page)
    if v.errors:
        return 2
    if "against" in rep:
        a = rep["against"]
        return 1 if a["different"] or a["only_in_log"] or a["only_in_golden"] else 0
    return 0
