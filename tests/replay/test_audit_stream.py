"""The second process's checks stream to the first as they are made: paired in order whichever
side runs ahead, the rows already handed over skipped if the work is redone here, and the real
fork gives the one-process verdict on a log long enough to stream in several pieces."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from replay.audit.compliance import CommandCompliance
from replay.audit.pairing import TailPairing
from replay.audit.tail_proc import SEND_ROWS, RowBatch, TailJob, _without_first, run_tail
from replay.scenario import ScenarioSpec, record_scenario
from tests.replay.conftest import SCENARIO, audit_cli

Row = tuple[int, str, float, float]


def _rows(n: int, seed: int) -> tuple[list[Row], list[RowBatch]]:
    """n logged tail rows (stamp, drone, cap, output) and their checks in random runs: some
    over their cap, some not reproduced, some not recomputed."""
    rng = random.Random(seed)
    rows, checks, batch_caps, batch_diffs = [], [], [], {}  # type: ignore[var-annotated]
    for k in range(n):
        cap = rng.uniform(0.0, 3.0)
        out = cap + (0.5 if rng.random() < 0.01 else -rng.uniform(0.0, cap))
        rows.append((k * 20_000_000, f"d{k % 7}", cap, out))
        roll = rng.random()
        if roll < 0.01:
            batch_diffs[len(batch_caps)] = {"cap_mps": (cap, cap + 1.0)}
            batch_caps.append(cap + 1.0)
        elif roll < 0.015:
            batch_diffs[len(batch_caps)] = None
            batch_caps.append(None)
        else:
            batch_caps.append(cap)
        if rng.random() < 0.002 or k == n - 1:
            checks.append((batch_caps, batch_diffs))
            batch_caps, batch_diffs = [], {}
    return rows, checks


def _in_order(rows: list[Row], checks: list[RowBatch]) -> CommandCompliance:
    cmd = CommandCompliance()
    flat = [(c, diffs.get(i, {})) for caps, diffs in checks for i, c in enumerate(caps)]
    for (stamp, drone, cap, out), (rec_cap, diff) in zip(rows, flat, strict=True):
        row = SimpleNamespace(stamp_ns=stamp, drone_id=drone, cap_mps=cap)
        cmd.feed_row(row, cap, rec_cap, diff, out)
    return cmd


@pytest.mark.parametrize(("seed", "checks_first"), [(1, 0.9), (2, 0.01), (3, 0.2)])
def test_checks_pair_in_order_whichever_side_is_ahead(seed: int, checks_first: float) -> None:
    rows, checks = _rows(70_000 + 500 * seed, seed)  # past the point where paired rows are dropped
    want = _in_order(rows, checks).result()
    pairing = TailPairing(CommandCompliance())
    rng, r, c, most = random.Random(seed), 0, 0, 0
    while r < len(rows) or c < len(checks):
        if c < len(checks) and (r == len(rows) or rng.random() < checks_first):
            pairing.pair([checks[c]])  # the second process ahead by a run
            c += 1
        else:
            for stamp, drone, cap, out in rows[r : r + rng.randint(1, 3000)]:
                pairing.push(stamp, drone, cap, out)  # this one ahead by some rows
                r += 1
            pairing.pair([])
        most = max(most, pairing.waiting_checks)
    got = pairing.command.result()
    assert got == want and pairing.mismatch() is None
    if checks_first > 0.5:
        assert most > 10_000  # checks did wait for their rows
    assert want["violations"] > 100 and want["recomputed_different"] > 100


def test_rows_and_checks_that_do_not_pair_up_are_an_error() -> None:
    rows, checks = _rows(5000, 9)
    short = TailPairing(CommandCompliance())
    for row in rows[:-1]:
        short.push(*row)
    short.pair(checks)
    long = TailPairing(CommandCompliance())
    for row in rows:
        long.push(*row)
    long.pair(checks[:-1])
    for p in (short, long):
        assert p.mismatch() is not None and "changed during the audit" in str(p.mismatch())


def test_work_redone_here_skips_the_rows_handed_over() -> None:
    size = SCENARIO.stat().st_size
    batches: list[RowBatch] = []
    run_tail([str(SCENARIO)], None, size // 3, batches.append)
    flat = [(c, d.get(i, {})) for caps, d in batches for i, c in enumerate(caps)]
    for skip in (0, 1, 377, len(flat) - 1, len(flat)):
        rest = [
            (c, d.get(i, {}))
            for caps, d in _without_first(batches, skip)
            for i, c in enumerate(caps)
        ]
        assert rest == flat[skip:]
    job = TailJob([SCENARIO], None, size // 3, fork=False)
    job._taken = 377  # as if the child had handed over that many rows, then died
    got, chain = job.finish()
    assert chain.ok and [c for caps, _ in got for c in caps] == [c for c, _ in flat[377:]]


@pytest.fixture(scope="module")
def streamed_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A log whose tail spans several messages of the second process."""
    out = tmp_path_factory.mktemp("stream")
    path = record_scenario(out, ScenarioSpec(n_drones=20), 12.0, 1_765_500_000_000_000_000)
    assert 2 * SEND_ROWS < 20 * 12 * 50 * 0.5  # at least half the rows are the tail's
    return path


def test_a_real_fork_streams_the_tail_and_gives_the_one_process_verdict(streamed_log: Path) -> None:
    assert audit_cli(streamed_log, "2") == audit_cli(streamed_log, "1")


def test_a_child_killed_at_once_is_redone_here(streamed_log: Path) -> None:
    """In a fresh process (this one may hold zenoh's threads, which rule a fork out)."""
    code = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "from replay.audit.tail_proc import TailJob\n"
        "p = Path(sys.argv[1])\n"
        "job = TailJob([p], None, p.stat().st_size // 3)\n"
        "assert job.started\n"
        "job._proc.kill()\n"
        "got, chain = job.finish()\n"
        "clean = TailJob([p], None, p.stat().st_size // 3)\n"
        "want, chain2 = clean.finish()\n"
        "flat = lambda bs: [c for caps, _ in bs for c in caps]\n"
        "print(json.dumps([flat(got) == flat(want), len(flat(got)), chain.ok, chain2.ok]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(streamed_log)],
        capture_output=True, text=True, timeout=180, check=True,
    )  # fmt: skip
    same, n, ok1, ok2 = json.loads(out.stdout.strip().splitlines()[-1])
    assert same and n > 2 * SEND_ROWS and ok1 and ok2
