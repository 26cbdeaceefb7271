"""A recorder killed with SIGKILL mid-run leaves a log that audits, with the loss bounded.

Two rates: 4 drones at 50 Hz, where a 64 KiB chunk fills in about half a second, and 1 drone at
5 Hz, where it would take most of a minute, so only the periodic flush (0.5 s, the default
config) bounds what a SIGKILL loses.
"""

from __future__ import annotations

import itertools
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from replay.audit.run import audit_logs
from replay.reader import LogReader
from supervisor.recording.config import RecorderConfig

CHILD = Path(__file__).with_name("sigkill_child.py")
# The documented bound (docs/recording.md, "Crash safety"): one 0.5 s flush interval plus the
# writer's 50 ms poll; the rest is slack for a loaded 2-core machine. A flush interval raised to
# 1 s or more fails it.
LOSS_BOUND_S = 0.9


class _Child:
    def __init__(self, proc: subprocess.Popen[str], lines: queue.Queue[str], log: Path) -> None:
        self.proc, self.lines, self.log = proc, lines, log

    def wait_tick(self, n: int) -> None:
        while not self.lines.get(timeout=30).startswith(f"tick {n}"):
            pass

    def kill(self) -> int:
        kill_ns = time.time_ns()
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=10)
        assert self.proc.returncode == -signal.SIGKILL
        return kill_ns


@contextmanager
def _recorder(tmp_path: Path, *args: str) -> Iterator[_Child]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])}
    err = (tmp_path / "child.stderr").open("w")
    proc = subprocess.Popen(
        [sys.executable, str(CHILD), str(tmp_path), *args],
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
        yield _Child(proc, lines, Path(line.split(maxsplit=1)[1].strip()))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(timeout=5)
        proc.stdout.close()
        err.close()


def _recovered(log: Path) -> tuple[int, int, LogReader]:
    with open(log, "rb") as f:
        reader = LogReader(f)
        msgs = list(reader.messages())
    return len(msgs), sum(len(m.data) for m in msgs), reader


def _audits_as_truncated(log: Path, n: int) -> None:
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


def test_sigkill_loses_at_most_about_one_flush_interval(tmp_path: Path) -> None:
    with _recorder(tmp_path) as child:
        child.wait_tick(100)  # 2 s of flight
        time.sleep(0.33)  # kill between two flushes
        kill_ns = child.kill()
    n, _, reader = _recovered(child.log)
    rep = reader.report
    assert not rep.complete and n > 0
    assert rep.last_log_time_ns is not None
    loss_s = (kill_ns - rep.last_log_time_ns) / 1e9
    print(f"\nSIGKILL: last recorded stamp {loss_s:.3f} s before the kill; {rep.summary()}")
    assert 0.0 <= loss_s <= LOSS_BOUND_S
    _audits_as_truncated(child.log, n)


def test_the_flush_interval_bounds_the_loss_when_chunks_fill_slowly(tmp_path: Path) -> None:
    """1 drone at 5 Hz: far less than one chunk in the whole run, so without the periodic flush
    nothing would reach the file before the kill. The file on disk must grow at least once
    per flush interval (watched for 4 s), and the SIGKILL lose at most about one interval."""
    chunk = RecorderConfig().chunk_size_bytes
    growths: list[int] = []  # monotonic ns of every change of the file's size
    with _recorder(tmp_path, "1", "5") as child:
        child.wait_tick(5)  # 1 s of flight: the recorder's thread is running
        size = child.log.stat().st_size
        start = time.monotonic_ns()
        while (now := time.monotonic_ns()) - start < 4_000_000_000:
            if (new := child.log.stat().st_size) != size:
                size = new
                growths.append(now)
            time.sleep(0.01)
        time.sleep(0.2)
        kill_ns = child.kill()
    n, data_bytes, reader = _recovered(child.log)
    rep = reader.report
    assert rep.last_log_time_ns is not None
    loss_s = (kill_ns - rep.last_log_time_ns) / 1e9
    marks = [start, *growths, now]
    longest_s = max(b - a for a, b in itertools.pairwise(marks)) / 1e9
    print(
        f"\nslow fleet: {len(growths)} writes in 4 s, longest without one {longest_s:.3f} s; "
        f"{n} messages, {data_bytes} bytes of records (chunk {chunk}); SIGKILL lost {loss_s:.3f} s"
    )
    assert data_bytes < chunk  # no chunk filled: only the periodic flush wrote to the file
    assert longest_s <= LOSS_BOUND_S
    assert 0.0 <= loss_s <= LOSS_BOUND_S
    _audits_as_truncated(child.log, n)
