"""`fleetsafe demo` end to end: supervisor subprocess, fleet over zenoh, summary, recording."""

import subprocess
import sys
from pathlib import Path


def test_demo_runs_and_reports(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "demo", "--duration", "4", "--drones", "3",
         "--quiet", "--record", str(logs)],
        capture_output=True, text=True, timeout=90,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    text = out.stdout
    assert "crossings per minute" in text and "throughput governed / ungoverned" in text
    # both separation models by default, each in its own governed run and column
    lines = text.splitlines()
    (throughput,) = [ln for ln in lines if ln.startswith("  throughput governed / ungoverned: ")]
    assert "speed model" in throughput and "closing model" in throughput, throughput
    for model in ("speed", "closing"):
        # one definition of "force limit met" (supervisor/core/force_limit.py), worded alike
        # by the demo's own check and by the audit of the log it recorded
        (governed,) = [ln for ln in lines if ln.startswith(f"  governed ({model} model): force")]
        (audited,) = [
            ln
            for ln in lines
            if ln.startswith("  audit of the recorded log") and ln.endswith(f"({model} model)")
        ]
        for line in (governed, audited):
            assert (
                "while the force cap bound" in line and "at the measured speed - 0.05 m/s" in line
            )
        assert "audit of the recorded log: FAIL" not in audited, audited
        received = int(text.split(f"[{model}] limited commands received: ")[1].split(",")[0])
        # about one per command at 50 Hz; fewer on a loaded machine (a drone whose two
        # commands reach the supervisor within one loop iteration is answered once)
        assert received > 3 * 4 * 50 * 0.5
        assert f"recorded: {model} model: 1 file(s)" in text and list(logs.glob(f"{model}/*.mcap"))
