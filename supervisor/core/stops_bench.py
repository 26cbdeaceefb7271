"""`fleetsafe bench stops`: what active operator stops add to a decision, against `decide`.

For each fleet size, one whole-fleet `decide` (the baseline, measured in the same run) and
`apply_stops` laying three active stops over its batch: a fleet hold, a zone landing (a
polygon test per drone) and a drone hold. With no stop active the supervisor skips the overlay
entirely, so this is the price only while someone has stopped something.
"""

from __future__ import annotations

import argparse

import numpy as np

from profiles.loading import load_airframe, load_body_regions, load_policy
from supervisor.arguments import Flatten, comma_list, number_in
from supervisor.core.bench import NOW_NS, _rate, _scene
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import F64, DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.state import FleetState, PersonSnapshot
from supervisor.core.stopped import apply_stops
from supervisor.stops.latch import DRONE, FLEET, HOLD, LAND, ZONE, Scope, Stop

DRONES = (10, 100, 1000)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sizes = comma_list(number_in(1, 100_000, integer=True))
    parser.add_argument("--drones", type=sizes, nargs="+", action=Flatten,
                        help="fleet sizes, comma-separated (default: 10,100,1000)")  # fmt: skip
    parser.add_argument("--seconds", type=number_in(0.0, 60.0, low_open=True), default=0.4,
                        help="time budget per cell")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    regions = load_body_regions()
    model = CapModel([load_airframe("cognifly-carbon")], regions, load_policy("default"))
    timeouts = Timeouts()
    rng = np.random.default_rng(7)
    zone = Scope(ZONE, "bay", ((-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)))
    stops = [
        Stop("all", Scope(FLEET), HOLD, "bench", "op", 1),
        Stop("bay", zone, LAND, "bench", "op", 2),
        Stop("one", Scope(DRONE, "d3"), HOLD, "bench", "op", 3),
    ]
    print("fleetsafe bench stops: 3 active stops (fleet hold, zone land, drone hold)")
    print(f"{'drones':>7} {'decide us':>10} {'stops us':>9} {'stops/decide':>13}")
    for n in args.drones or DRONES:
        fleet, det = _scene(model, n, 3, rng)
        snap = det.snapshot(NOW_NS)
        batch = decide(model, fleet, snap, NOW_NS, timeouts)

        def decided(fleet: FleetState = fleet, snap: PersonSnapshot = snap) -> None:
            decide(model, fleet, snap, NOW_NS, timeouts)

        def stopped(batch: DecisionBatch = batch, pos: F64 = fleet.position_m) -> None:
            apply_stops(batch, pos, stops)

        r_decide = _rate(decided, args.seconds)
        r_stops = _rate(stopped, args.seconds)
        print(f"{n:>7} {1e6 / r_decide:>10.1f} {1e6 / r_stops:>9.1f} "
              f"{r_decide / r_stops:>12.2f}x")  # fmt: skip
    return 0
