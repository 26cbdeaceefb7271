"""A recorder process for the SIGKILL tests: drones in real time until killed (the default
recorder config; 4 drones at 50 Hz unless told otherwise).

    python tests/recording/sigkill_child.py OUT_DIR [N_DRONES RATE_HZ]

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
    n_drones, rate_hz = (int(sys.argv[2]), float(sys.argv[3])) if len(sys.argv) > 3 else (4, 50.0)
    clock = SystemClock()
    start = clock.now_ns()
    fleet = SyntheticFleet(ScenarioSpec(n_drones=n_drones, rate_hz=rate_hz, faults=False), start)
    rec = Recorder(RecorderConfig(directory=out), fleet.session_info("sigkill"), clock=clock)
    print("ready", rec.stats().files[0], flush=True)
    period_s = 1.0 / rate_hz
    next_t = time.monotonic()
    n = 0
    while True:
        fleet.step(rec, clock.now_ns())
        n += 1
        if n % round(rate_hz) == 0:
            print("tick", n, flush=True)
        next_t += period_s
        time.sleep(max(0.0, next_t - time.monotonic()))


if __name__ == "__main__":
    main()
