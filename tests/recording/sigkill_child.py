"""A recorder process for the SIGKILL test: 4 drones at 50 Hz in real time until killed.

    python tests/recording/sigkill_child.py OUT_DIR

Prints "ready <log path>" once the first file is open, then "tick <n>" every second.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import SystemClock
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder


def main() -> None:
    out = Path(sys.argv[1])
    clock = SystemClock()
    start = clock.now_ns()
    fleet = SyntheticFleet(ScenarioSpec(n_drones=4, faults=False), start)
    rec = Recorder(RecorderConfig(directory=out), fleet.session_info("sigkill"), clock=clock)
    print("ready", rec.stats().files[0], flush=True)
    period_s = 1.0 / 50.0
    next_t = time.monotonic()
    n = 0
    while True:
        fleet.step(rec, clock.now_ns())
        n += 1
        if n % 50 == 0:
            print("tick", n, flush=True)
        next_t += period_s
        time.sleep(max(0.0, next_t - time.monotonic()))


if __name__ == "__main__":
    main()
