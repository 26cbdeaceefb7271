"""A recorder killed with SIGKILL mid-run leaves a log that audits, with the loss bounded."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from replay.audit.run import audit_logs
from replay.reader import LogReader

CHILD = Path(__file__).with_name("sigkill_child.py")


def test_sigkill_loses_at_most_about_one_second(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])}
    err = (tmp_path / "child.stderr").open("w")
    proc = subprocess.Popen(
        [sys.executable, str(CHILD), str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=err,
        text=True,
        env=env,
    )
    lines: queue.Queue[str] = queue.Queue()
    assert proc.stdout is not None
    reader = threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True)
    reader.start()
    try:
        line = lines.get(timeout=60)
        assert line.startswith("ready"), (line, (tmp_path / "child.stderr").read_text())
        log = Path(line.split(maxsplit=1)[1].strip())
        while not lines.get(timeout=30).startswith("tick 100"):  # 2 s of flight
            pass
        time.sleep(0.33)  # kill between two flushes
        kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(timeout=5)
        proc.stdout.close()
        err.close()
    assert proc.returncode == -signal.SIGKILL

    with open(log, "rb") as f:
        reader = LogReader(f)
        n = sum(1 for _ in reader.messages())
    rep = reader.report
    assert not rep.complete and n > 0
    assert rep.last_log_time_ns is not None
    loss_s = (kill_ns - rep.last_log_time_ns) / 1e9
    print(f"\nSIGKILL: last recorded stamp {loss_s:.3f} s before the kill; {rep.summary()}")
    assert 0.0 <= loss_s <= 1.0

    result = audit_logs([log])
    (f,) = result.report["files"]
    assert not f["complete"] and f["messages"] == n
    chain = result.report["hash_chain"]
    assert chain["ok"], chain
    (fc,) = chain["files"]
    assert not fc["closed_cleanly"] and fc["verified_records"] > 0
    assert result.report["command_compliance"]["violations"] == 0
    assert result.report["command_compliance"]["recomputed_different"] == 0
    assert result.verdict == "WARN"
    assert any("cut at byte" in r and "not evidence of editing" in r for r in result.reasons)
