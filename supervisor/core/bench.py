"""`fleetsafe bench core`: decisions per second of the pure core, drones × persons.

Each cell times one `decide` over the whole fleet (a "decision" is one drone's decision) as
dispatched, and each of its two paths alone: the vectorized core and the per-drone fast path
(bit-identical; the dispatcher picks the cheaper by a cost model this table checks). Beside
them, a baseline measured in the same run: bare saturation of the same commands to a fixed
cap (the least any limiter must do). The ratio shows what the physics costs.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from profiles.loading import load_airframe, load_body_regions, load_policy
from supervisor.arguments import Flatten, comma_list, number_in
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.engine import decide, decide_vectorized
from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.scalar import decide_scalar
from supervisor.core.state import DetectionState, FleetState, PersonSnapshot, Source

NOW_NS = 1_700_000_000_000_000_000
DRONES = (1, 10, 100, 1000)
PERSONS = (1, 10, 100)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sizes = comma_list(number_in(1, 100_000, integer=True))
    parser.add_argument(
        "--drones",
        type=sizes,
        nargs="+",
        action=Flatten,
        help="fleet sizes, comma-separated (default: 1,10,100,1000)",
    )
    parser.add_argument(
        "--persons",
        type=sizes,
        nargs="+",
        action=Flatten,
        help="person counts, comma-separated (default: 1,10,100)",
    )
    parser.add_argument("--profile", default="cognifly-carbon", help="airframe id or TOML path")
    parser.add_argument("--policy", default="default", help="policy id or TOML path")
    parser.add_argument(
        "--seconds",
        type=number_in(0.0, 60.0, low_open=True),
        default=0.4,
        help="time budget per cell",
    )
    parser.add_argument("--seed", type=int, default=7, help="random seed of the scene")


def _scene(
    model: CapModel, n: int, m: int, rng: np.random.Generator
) -> tuple[FleetState, DetectionState]:
    fleet = FleetState([f"d{i}" for i in range(n)], [0] * n)
    for i in range(n):
        p = rng.uniform((-40, -20, 0.5), (40, 20, 3.0))
        fleet.apply_pose(
            Pose(f"d{i}", NOW_NS, tuple(p), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), NOW_NS
        )
        fleet.apply_command(
            VelocityCommand(f"d{i}", NOW_NS, tuple(rng.uniform(-8, 8, 3)), 0.0), NOW_NS
        )
    det = DetectionState([Source("cam", 500_000_000)])
    people = tuple(
        Person(f"p{j}", tuple(rng.uniform((-40, -20, 0), (40, 20, 0))), height_m=1.75)
        for j in range(m)
    )
    det.apply(Detections("cam", NOW_NS, people), NOW_NS)
    return fleet, det


def _rate(fn: Callable[[], None], budget_s: float) -> float:
    """Calls per second of fn() within a time budget (at least 3 calls)."""
    fn()
    calls, t0 = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        el = time.perf_counter() - t0
        if el >= budget_s and calls >= 3:
            return calls / el


def run(args: argparse.Namespace) -> int:
    regions = load_body_regions()
    model = CapModel([load_airframe(args.profile)], regions, load_policy(args.policy))
    timeouts = Timeouts()
    rng = np.random.default_rng(args.seed)
    print(f"fleetsafe bench core  profile={args.profile} policy={args.policy}")
    print(
        "decisions/s = drones x decide calls/s; us/call for the dispatched call, the\n"
        "vectorized path and the fast path alone; baseline = bare saturation"
    )
    header = (
        f"{'drones':>7} {'persons':>8} {'decide/s':>10} {'decisions/s':>13} "
        f"{'us/call':>9} {'vector':>9} {'fast':>9} {'baseline/s':>12} {'ratio':>7}"
    )
    print(header)
    for n in args.drones or DRONES:
        for m in args.persons or PERSONS:
            fleet, det = _scene(model, n, m, rng)
            snap = det.snapshot(NOW_NS)

            def core(fleet: FleetState = fleet, snap: PersonSnapshot = snap) -> None:
                decide(model, fleet, snap, NOW_NS, timeouts)

            def vector(fleet: FleetState = fleet, snap: PersonSnapshot = snap) -> None:
                decide_vectorized(model, fleet, snap, NOW_NS, timeouts)

            def fast(fleet: FleetState = fleet, snap: PersonSnapshot = snap, n: int = n) -> None:
                decide_scalar(model, fleet, snap, NOW_NS, timeouts, range(n))

            def bare(fleet: FleetState = fleet) -> None:
                v = fleet.cmd_velocity_mps
                s = np.sqrt(np.einsum("ij,ij->i", v, v))
                scale = np.where(s > 1.0, 1.0 / np.maximum(s, 1e-12), 1.0)
                _ = v * scale[:, None]

            r_core = _rate(core, args.seconds)
            r_vec = _rate(vector, args.seconds / 2)
            r_fast = _rate(fast, args.seconds / 2)
            r_bare = _rate(bare, args.seconds / 4)
            print(
                f"{n:>7} {m:>8} {r_core:>10.0f} {r_core * n:>13.0f} {1e6 / r_core:>9.1f} "
                f"{1e6 / r_vec:>9.1f} {1e6 / r_fast:>9.1f} "
                f"{r_bare * n:>12.0f} {r_bare / r_core:>6.0f}x"
            )
    return 0
