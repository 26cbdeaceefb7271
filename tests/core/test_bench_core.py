"""`fleetsafe bench core` runs and prints its table (a smoke test; figures are not asserted)."""

from __future__ import annotations

import subprocess
import sys


def test_bench_core_prints_decisions_per_second() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "supervisor.cli",
            "bench",
            "core",
            "--drones",
            "3",
            "--persons",
            "2",
            "--seconds",
            "0.02",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    lines = [ln.split() for ln in out.splitlines() if ln.strip() and ln.split()[0].isdigit()]
    assert lines and lines[0][:2] == ["3", "2"]
    assert float(lines[0][3]) > 0  # decisions/s
