"""README's tour as a test: `fleetsafe run --record` on a starter fleet from `fleetsafe init`,
`fleetsafe demo --connect` flying against it, `fleetsafe status` asking it how it served, then
the log audited and replayed. Real processes
throughout; the verdict must not be FAIL (a WARN is allowed only for gaps in the traffic, which
a starved simulator on a loaded host produces) and every decision must replay identically."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from replay.audit.run import audit_logs
from replay.rerun_core import replay_logs
from supervisor.cli import main as cli
from supervisor.service.config import load_config
from supervisor.service.process import SupervisorProcess, free_port


def test_demo_connect_gives_run_record_an_auditable_log(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    assert cli(["init", str(tmp_path / "site"), "--listen", endpoint]) == 0
    fleet = tmp_path / "site" / "fleet.toml"
    logs = tmp_path / "logs"
    config = load_config(fleet)
    config = config.model_copy(
        update={"recording": config.recording.model_copy(update={"directory": logs})}
    )
    with SupervisorProcess(config):
        out = subprocess.run(
            [sys.executable, "-m", "supervisor.cli", "demo", "--config", str(fleet),
             "--connect", endpoint, "--duration-s", "3", "--quiet"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        status = subprocess.run(  # the tour's `fleetsafe status`, after the demo's traffic
            [sys.executable, "-m", "supervisor.cli", "status", "--connect", endpoint],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"supervisor up on {endpoint} (sup-1)" in out.stdout
    assert status.returncode == 0, status.stderr
    assert (
        status.stdout.startswith("sup-1: 3 drones, ") and "µs per served command" in status.stdout
    )
    files = sorted(logs.glob("*.mcap"))
    assert files, "the supervisor recorded nothing"
    result = audit_logs(files)
    assert result.verdict != "FAIL", result.reasons
    if result.verdict == "WARN":
        assert all("gaps in the record" in r for r in result.reasons), result.reasons
    replayed = replay_logs(files)
    assert replayed.decisions > 3 * 3 * 10 and replayed.n_diff == 0 and not replayed.errors
