"""A disk that stops taking the log's writes (full, or failing) and later takes them again.

The supervisor must keep serving, count what the log lost, and record on once the disk has room:
the writer gives up its file (cut, as a crash leaves it) and tells the recorder, which starts the
next writer of the session, after a pause while starts keep failing. The failure is real: the
process's file-size limit (RLIMIT_FSIZE, with SIGXFSZ ignored) makes the kernel refuse every
write past it with EFBIG, as a full disk refuses them with ENOSPC. (Until 18 Dec the writer
read on and dropped every later record uncounted, never wrote again, and its file, closed at
the end, audited as PASS.)
"""

from __future__ import annotations

import resource
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from replay.audit.run import audit_logs
from replay.reader import LogReader
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import ManualClock
from supervisor.recording import schemas
from supervisor.recording.config import RecorderConfig
from supervisor.recording.encoding import GAP_TOPIC
from supervisor.recording.recorder import Recorder
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000
LIMIT_BYTES = 4096  # smaller than the log written by then, and than a new file's first records


@pytest.fixture
def file_size_limit() -> Iterator[None]:
    """`_limit` may be set within the test: restored after it, with SIGXFSZ's handler."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, handler)


def _limit(on: bool) -> None:
    """Refuse this process's writes past LIMIT_BYTES in any file, or lift the limit."""
    _, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT_BYTES if on else hard, hard))


def test_a_disk_that_refuses_writes_then_takes_them_is_recorded_on_in_the_next_file(
    tmp_path: Path, file_size_limit: None
) -> None:
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path, flush_interval_s=0.1)
    rec = Recorder(cfg, fleet.session_info(), clock=clock, placement="thread")
    during: dict[str, object] = {}
    for k in range(400):
        clock.set(START_NS + k * PERIOD_NS)
        fleet.step(rec, clock.now_ns())  # never blocked by the disk: the queue takes it
        time.sleep(0.005)
        if k == 100:
            _limit(True)
        if k == 250:
            during = rec.health()
            _limit(False)
    assert rec.flush()
    rec.close()
    health, stats = rec.health(), rec.stats()
    print(f"\ndisk refused writes for ~1.5 s: status then {during['error']!r}; "
          f"{stats.lost_with_writer} records lost, {stats.writer_restarts} restart(s), "
          f"files {[f.name for f in stats.files]}")  # fmt: skip
    # while the disk refused writes: the loss counted, and said why
    assert "writer could not restart" in str(during["error"])
    assert "File too large" in str(during["last_writer_failure"])
    assert int(str(during["lost_with_writer"])) > 0
    # once it took them again: recorded on in the next file, the error cleared
    assert health["error"] is None and stats.writer_restarts == 1
    first, second = stats.files
    assert second.name.endswith("-00001.mcap") and len(list(tmp_path.glob("*.mcap"))) == 2
    with open(second, "rb") as f:
        messages = list(LogReader(f).messages())
    (gap,) = [schemas.RecorderGapMsg.FromString(m.data) for m in messages if m.topic == GAP_TOPIC]
    assert gap.lost_records == stats.lost_with_writer == stats.dropped
    assert "File too large" in gap.reason and gap.previous_file == first.name
    # the audit: the first file cut, the loss counted and explained, nothing excused outside
    # the restart's run, and the decisions after it reproduced
    result = audit_logs([tmp_path])
    assert result.verdict == "WARN", result.reasons
    assert any("cut at byte" in r for r in result.reasons)
    assert (f"{stats.dropped} records dropped by the recorder (lost with its writer: the "
            "writer failed: OSError: [Errno 27] File too large)") in result.reasons  # fmt: skip
    cc = result.report["command_compliance"]
    assert cc["recomputed_different"] == cc["drop_runs"]["recomputed_different_inside"]
    gaps = result.report["gaps"]  # the streams' gaps are the lost records: inside the run
    print(f"gaps {gaps['count']}, inside the restart's run {gaps['in_drop_runs']}")
    assert gaps["count"] > 0 and gaps["in_drop_runs"] == gaps["count"]
    assert cc["decisions"] > cc["drop_runs"]["decisions_inside"] + 100
