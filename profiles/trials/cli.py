"""`fleetsafe profile build|synth`: impact-trial campaign -> airframe profile, or a synthetic one.

fleetsafe profile build MANIFEST [-o OUT.toml] [--report DIR] [--conservative]
fleetsafe profile synth OUTDIR [--config carbon-0 ...] [--trials N] [--seed S]
"""

from __future__ import annotations

import argparse
import sys

from profiles.trials.errors import TrialsError
from profiles.trials.paper_rows import ROWS
from supervisor.arguments import input_file, number_in, output_dir, output_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="profile_command", metavar="{build,synth}", required=True)
    b = sub.add_parser(
        "build", help="process an impact-trial campaign and write an airframe profile"
    )
    b.add_argument("manifest", type=input_file, help="campaign manifest (TOML)")
    b.add_argument(
        "-o",
        "--output",
        type=output_file,
        help="profile TOML (default: <id>.toml beside the manifest)",
    )
    b.add_argument("--report", type=output_dir, metavar="DIR", help="write DIR/report.html")
    b.add_argument(
        "--conservative",
        action="store_true",
        help="store the upper E_r and lower Δt prediction bounds, not the means",
    )
    b.add_argument(
        "--confidence",
        type=number_in(0.5, 1.0, low_open=True),
        default=0.95,
        help="one-sided bound level",
    )
    b.add_argument(
        "--duration-model",
        choices=("constant", "poly"),
        default="constant",
        help="contact duration: one constant, or a polynomial in speed",
    )
    b.add_argument(
        "--max-degree",
        type=number_in(0, 4, integer=True),
        default=2,
        help="highest E_r(v) order tried",
    )
    b.add_argument(
        "--range-margin-mps",
        type=float,
        default=0.0,
        metavar="M",
        help="widen each fit's valid range beyond the trials' [min v_i, max v_i] by M m/s "
        "(default 0: trusted only where trials were run)",
    )
    b.add_argument(
        "--skip-bad",
        action="store_true",
        help="report and skip trials that fail, instead of stopping",
    )
    s = sub.add_parser("synth", help="write a synthetic campaign (manifest, CSVs, truth)")
    s.add_argument("outdir", type=output_dir, help="folder for the campaign (created)")
    s.add_argument(
        "--config",
        action="append",
        choices=sorted(ROWS),
        metavar="CONFIG",
        help=f"paper row, repeatable for one airframe ({', '.join(ROWS)}); default carbon-0",
    )
    s.add_argument(
        "--trials",
        type=number_in(1, 1000, integer=True),
        default=4,
        help="trials per configuration",
    )
    s.add_argument("--seed", type=int, default=0, help="random seed of the synthetic noise")
    s.add_argument(
        "--spread", type=number_in(0.0, 10.0), default=1.0, help="scale of the table's SDs"
    )


def _build(args: argparse.Namespace) -> int:
    from profiles.trials.build import build_profile, profile_toml
    from profiles.trials.params import FitParams
    from profiles.trials.pipeline import process_campaign
    from profiles.trials.tables import fits_table, results_table, trials_table

    fit = FitParams(
        conservative=args.conservative,
        confidence=args.confidence,
        duration_model=args.duration_model,
        max_degree=args.max_degree,
        range_margin_mps=args.range_margin_mps,
    )
    campaign = process_campaign(args.manifest, skip_bad=args.skip_bad)
    for err in campaign.skipped:
        print(f"skipped: {err}", file=sys.stderr)
    profile, confs = build_profile(campaign, fit)
    print(trials_table(campaign.results))
    print()
    print(results_table(confs))
    print()
    print(fits_table(confs))
    out = args.output or args.manifest.parent / f"{profile.id}.toml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(profile_toml(profile, args.manifest), encoding="utf-8")
    kind = "conservative bounds" if args.conservative else "mean fits"
    print(f"\nwrote {out} ({profile.id}, {len(profile.impact_models)} impact model(s), {kind})")
    if args.report is not None:
        from profiles.trials.report import write_report

        path = write_report(args.report, campaign, confs, fit)
        print(f"wrote {path}")
    return 0


def _synth(args: argparse.Namespace) -> int:
    from profiles.trials.synth import write_campaign

    configs = args.config or ["carbon-0"]
    path = write_campaign(args.outdir, configs, args.trials, args.seed, spread=args.spread)
    print(
        f"wrote {path} ({len(configs) * args.trials} trials of {', '.join(configs)}; "
        f"truth in {path.parent / 'truth.toml'})"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        return _build(args) if args.profile_command == "build" else _synth(args)
    except (TrialsError, ValueError) as err:
        print(f"fleetsafe profile {args.profile_command}: {err}", file=sys.stderr)
        return 2
