"""Regenerate tests/data/scenario.mcap: the checked-in replay regression scenario.

    python tests/data/make_scenario.py

Deterministic: the synthetic fleet (replay/scenario.py) drives the core and the recorder with a
ManualClock; checkpoints are placed by explicit flushes every 0.5 s of log time, never by the
wall clock. Regenerate only when a core change is meant to change decisions, and say so in the
commit.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from replay.scenario import ScenarioSpec, record_scenario

START_NS = 1_765_500_000_000_000_000  # 2025-12-12T00:40:00Z
DURATION_S = 10.0
OUT = Path(__file__).with_name("scenario.mcap")


def main() -> int:
    # a fixed directory: the recorder config (logged) names it, and the file stays byte-stable
    work = Path(tempfile.gettempdir()) / "fleetsafe-make-scenario"
    shutil.rmtree(work, ignore_errors=True)
    path = record_scenario(work, ScenarioSpec(n_drones=3), DURATION_S, START_NS)
    shutil.copyfile(path, OUT)
    shutil.rmtree(work)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
