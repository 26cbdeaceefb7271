"""`fleetsafe bench capacity`: the fleet one supervisor sustains on this box, and past it.

Measured as `fleetsafe bench e2e` measures (the same fleet config and `fleetsafe run --config
FILE --record DIR`, the same sender and receiver in processes of their own, the same CPU
reading), in two parts:

1. **Sustainable**: the largest fleet (drones at `--rate` Hz commands, `--pose-rate` Hz
   poses) with at least `--min-answered` of its commands answered with served commands and no
   fail-safe hover, found by bisection between `--low` and `--high` drones, one supervisor run
   per step, until the bracket is narrower than `--resolution` of its lower end. One run per
   step on a noisy box: the figure is approximate, and repeated runs show its spread.
2. **Overload**: `--factor` × that fleet (2 by default: the issue's "2× the sustainable
   rate"), beside the bare relay at the same size in the same run. It prints who is served,
   who hovers and why: the served fraction, the p99 of served commands, hovers by reason, the
   drones served at least once, and the longest stretch of the window with no served reply to
   any drone (a whole-fleet hover or silence shows there).

Figures only; nothing here is asserted in a test.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any

from supervisor.arguments import number_in
from supervisor.service import bench, status_rates


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--low", type=number_in(1, 100_000, integer=True), default=100,
        help="the smallest fleet tried (drones)",
    )  # fmt: skip
    parser.add_argument(
        "--high", type=number_in(2, 100_000, integer=True), default=1000,
        help="the largest fleet tried (drones)",
    )  # fmt: skip
    parser.add_argument(
        "--min-answered", type=number_in(0.01, 1.0), default=0.98,
        help="the answered fraction a sustained fleet reaches, with no fail-safe hover",
    )  # fmt: skip
    parser.add_argument(
        "--resolution", type=number_in(0.01, 1.0), default=0.1,
        help="stop when the bracket is narrower than this fraction of its lower end",
    )  # fmt: skip
    parser.add_argument(
        "--factor", type=number_in(1.0, 100.0), default=2.0,
        help="the overload run's fleet, as a multiple of the sustained one",
    )  # fmt: skip
    parser.add_argument(
        "--duration-s", dest="duration", type=number_in(0.2, 600.0), default=6.0,
        help="measured seconds per run",
    )  # fmt: skip
    bench.add_load_arguments(parser)


def sustained(r: dict[str, Any], min_answered: float) -> bool:
    return bool(r["answered"] >= min_answered and r["hovers"] == 0)


def bisect(
    low: int, high: int, ok: Callable[[int], bool], resolution: float
) -> tuple[int | None, int | None]:
    """(the largest size seen to pass, the smallest seen to fail), by bisection in [low, high];
    (None, low) if `low` fails, (high, None) if `high` passes."""
    if not ok(low):
        return None, low
    if ok(high):
        return high, None
    lo, hi = low, high
    while hi - lo > max(1, math.ceil(lo * resolution)):
        mid = (lo + hi) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def _step_line(n: int, r: dict[str, Any], passed: bool) -> str:
    return (
        f"  {n:>6} drones: {r['answered']:>6.1%} answered, {r['hovers']:>5.0f} hovers, "
        f"p99 {r['p99_ms']:>7.1f} ms, {r['cpu_main_us']:.1f} + {r['cpu_children_us']:.1f} µs "
        f"per served command, loop busy {r['loop_busy']:.0%} -> "
        f"{'sustained' if passed else 'not sustained'}"
    )


def run(args: argparse.Namespace) -> int:
    if args.high <= args.low:
        print(f"fleetsafe bench capacity: --high {args.high} must exceed --low {args.low}",
              file=sys.stderr)  # fmt: skip
        return 2
    print(
        f"fleetsafe bench capacity: {args.rate:g} Hz commands, {args.pose_rate:g} Hz poses, "
        f"{args.duration:g} s measured per run, recording {'off' if args.no_record else 'on'}; "
        f"sustained = at least {args.min_answered:.0%} answered and no fail-safe hover; "
        f"{os.cpu_count()} CPUs shared by server, sender and receiver; "
        f"load average {os.getloadavg()[0]:.1f}",
        flush=True,
    )
    steps: list[dict[str, Any]] = []

    def ok(n: int) -> bool:
        r = bench.supervisor_run(n, args)
        passed = sustained(r, args.min_answered)
        steps.append({"drones": n, "sustained": passed, "supervisor": r})
        print(_step_line(n, r, passed), flush=True)
        return passed

    best, failed = bisect(args.low, args.high, ok, args.resolution)
    if best is None:
        print(f"not even {args.low} drones were sustained: lower --low")
        return 1
    if failed is None:
        print(f"{best} drones were sustained: the capacity is beyond --high")
    else:
        print(f"sustained: {best} drones ({failed} were not)")
    over = max(best + 1, round(best * args.factor))
    relay, sup = bench.relay_run(over, args), bench.supervisor_run(over, args)
    reasons = f" {sup['hovers_by_reason']}" if sup["hovers"] else ""
    print(f"at {over} drones ({over / best:.2f}× the sustained fleet), beside the relay:")
    print(bench.HEADER)
    print(bench.row_line(over, relay, sup))
    print(
        f"         served {sup['answered']:.1%} of the commands sent (p99 of served "
        f"{sup['p99_ms']:.1f} ms); {sup['drones_served']:.0f} of {sup['drones_heard']:.0f} "
        f"drones heard were served at least once; {sup['hovers']:.0f} fail-safe hovers"
        f"{reasons} from "
        f"{sup['drones_with_hovers']:.0f} drones; the longest stretch with no drone served: "
        f"{sup['fleet_served_gap_ms']:.0f} ms; the decision loop busy {sup['loop_busy']:.0%} "
        f"of the window{status_rates.loop_split(sup['loop_on_cpu'], sup['loop_waiting_for_cpu'])}",
        flush=True,
    )
    whole_fleet = sup["drones_served"] == 0 or sup["fleet_served_gap_ms"] > 1000.0
    print(f"whole-fleet hover: {'YES' if whole_fleet else 'no'} (no drone served for over 1 s)")
    if args.json:
        out = {"steps": steps, "sustained": best, "not_sustained": failed,
               "overload": {"drones": over, "relay": relay, "supervisor": sup}}  # fmt: skip
        print(json.dumps(out))
    return 0
