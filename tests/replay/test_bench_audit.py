"""`fleetsafe bench audit` runs and prints its ratios (a smoke test; figures are not asserted)."""

from __future__ import annotations

import re
import subprocess
import sys

ARGS = ("--drones", "3", "--seconds", "1", "--repeat", "2")


def test_bench_audit_prints_both_ratios_with_their_rounds() -> None:
    out = subprocess.run(
        [*(sys.executable, "-m", "supervisor.cli", "bench", "audit"), *ARGS],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    assert re.search(r"log: 150 decisions", out)
    ratios = re.findall(r"/ raw iteration: +wall (\d+\.\d+) .*rounds (\d+\.\d+)-(\d+\.\d+)", out)
    assert len(ratios) == 2  # two processes, one process
    for best, lo, hi in ratios:
        assert 0 < float(lo) <= float(hi) and float(best) > 0
    (two, one) = re.findall(r"(\d+) MB with 2 processes, (\d+) MB with 1", out)[0]
    assert 30 < int(two) < 2000 and 30 < int(one) < 2000
