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

from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import ManualClock
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder

START_NS = 1_765_500_000_000_000_000  # 2025-12-12T00:40:00Z
DURATION_S = 10.0
OUT = Path(__file__).with_name("scenario.mcap")


def record(out_dir: Path, spec: ScenarioSpec, duration_s: float, start_ns: int) -> Path:
    clock = ManualClock(start_ns)
    fleet = SyntheticFleet(spec, start_ns)
    config = RecorderConfig(directory=out_dir, flush_interval_s=10.0)
    rec = Recorder(config, fleet.session_info(), clock=clock, session_id="scenario")
    period_ns = round(1e9 / spec.rate_hz)
    flush_every = round(0.5 * spec.rate_hz)
    for k in range(round(duration_s * spec.rate_hz)):
        clock.set(start_ns + k * period_ns)
        fleet.step(rec, clock.now_ns())
        if k % flush_every == flush_every - 1:
            rec.flush()
    rec.close()
    (path,) = rec.stats().files
    return path


def main() -> int:
    # a fixed directory: the recorder config (logged) names it, and the file stays byte-stable
    work = Path(tempfile.gettempdir()) / "fleetsafe-make-scenario"
    shutil.rmtree(work, ignore_errors=True)
    path = record(work, ScenarioSpec(n_drones=3), DURATION_S, START_NS)
    shutil.copyfile(path, OUT)
    shutil.rmtree(work)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
