"""`fleetsafe bench caps`: how long a safety card takes, as a user waits for it.

Times, over `--rounds` rounds (best and median wall time, and the CPU time the process used,
user + sys, which a loaded host inflates far less than wall time), in fresh subprocesses:
- `fleetsafe caps` computing its card (`python -m supervisor.cli caps --no-cache --profile P
  --policy Q`), as before the card cache, and as a user sees it again for the same files
  (`profiles.card_cache` hit, in a cache directory of the benchmark's own);
- the baseline measured in the same run: the same interpreter importing the same modules
  and exiting (`python -c "import supervisor.cli, profiles.card"`), and a bare `python -c pass`.
The card's own work is the difference from the import baseline. In-process, it also times
`render_card` alone (wall and CPU time). Figures only: nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import redirect_stdout


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rounds", type=int, default=5, help="subprocess rounds per command")
    parser.add_argument("--profile", default="cognifly-carbon", help="airframe id or TOML path")
    parser.add_argument("--policy", default="default", help="policy id or TOML path")


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(cmd: list[str], rounds: int) -> tuple[float, float, float]:
    """(best wall, median wall, median CPU) seconds of `cmd` run `rounds` times."""
    walls, cpus = [], []
    for _ in range(max(rounds, 1)):
        c0, t0 = _children_cpu_s(), time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        cpus.append(_children_cpu_s() - c0)
    return min(walls), statistics.median(walls), statistics.median(cpus)


def run(args: argparse.Namespace) -> int:
    py = sys.executable
    caps = [py, "-m", "supervisor.cli", "caps", "--profile", args.profile, "--policy", args.policy]
    imports = [py, "-c", "import supervisor.cli, profiles.card, profiles.loading"]
    bare = [py, "-c", "pass"]
    with tempfile.TemporaryDirectory() as cache:
        os.environ["FLEETSAFE_CACHE_DIR"] = cache  # the subprocesses' cache, and only theirs
        subprocess.run(caps, check=True, stdout=subprocess.DEVNULL)  # fill it
        rows = [
            ("python -c pass", _timed(bare, args.rounds)),
            ("import only (baseline)", _timed(imports, args.rounds)),
            ("caps, computed", _timed([*caps, "--no-cache"], args.rounds)),
            ("caps, cached card", _timed(caps, args.rounds)),
        ]
    from profiles.card import render_card
    from profiles.loading import (
        load_airframe_with_hash,
        load_body_regions_with_hash,
        load_policy_with_hash,
    )

    reg = load_body_regions_with_hash()
    af = load_airframe_with_hash(args.profile)
    pol = load_policy_with_hash(args.policy, reg.model)
    walls, cpus = [], []
    for _ in range(max(args.rounds, 1)):
        w0, c0 = time.perf_counter(), time.process_time()
        with redirect_stdout(io.StringIO()):
            render_card(af, pol, reg)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    print(
        f"bench caps: {args.profile} under {args.policy}, {args.rounds} rounds (fresh subprocesses)"
    )
    for name, (best, med, cpu) in rows:
        print(
            f"  {name:<24} wall best {best:6.3f} s  median {med:6.3f} s   CPU median {cpu:6.3f} s"
        )
    start, base, card, hit = (r[1][2] for r in rows)
    print(f"  card's own CPU (computed - import baseline)   {card - base:6.3f} s")
    print(f"  computed CPU / bare interpreter CPU           {card / start:6.1f} x")
    print(f"  cached CPU / bare interpreter CPU             {hit / start:6.1f} x")
    print(f"  cached wall median / computed wall median     {rows[3][1][1] / rows[2][1][1]:6.2f}")
    print(
        f"  render_card in-process: wall best {min(walls):.4f} s, "
        f"CPU best {min(cpus):.4f} s per card"
    )
    return 0
