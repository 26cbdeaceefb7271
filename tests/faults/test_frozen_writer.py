"""The recorder's writer frozen with SIGSTOP (a disk that hangs under it) delays no drone: the
decision process hands records to a bounded queue that never blocks it, and a freeze that
outlasts the queue drops records and counts them. The writer is not declared dead (it
resumes), and the log written around the freeze audits as WARN, naming what was dropped, with
its hash chain intact. The log marks where the run of drops began and ends it with a resync of
the inputs it took, so every decision after it is reproduced exactly. (Until 18 Dec this
audited as FAIL: the decisions after the freeze, recomputed from the logged inputs without the
dropped ones, came out "over cap" against a recomputed stale-source or stale-input cap; then,
until the resync, they were excused log-wide as a WARN.)
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
import zenoh

from replay.audit.run import audit_logs
from tests.deploy.loopback import Proc, client, free_port, wait_for
from tests.faults.rig import TTL_NS, DroneSide, status, write_fleet

DRONES = [f"d{i}" for i in range(1, 13)]
QUEUE_MAX_RECORDS = 500  # so that a few seconds of this fleet's records outlast the queue
BASELINE_S = 1.5
FROZEN_S = 4.0
MS = 1_000_000


def _recording(session: zenoh.Session) -> dict[str, object]:
    recording = status(session)["recording"]
    assert isinstance(recording, dict)
    return recording


@pytest.mark.slow
def test_a_frozen_writer_delays_no_drone_and_its_losses_are_counted(tmp_path: Path) -> None:
    fleet = write_fleet(tmp_path, DRONES, mode="peer")
    logs = tmp_path / "logs"
    fleet.write_text(
        fleet.read_text()
        + f'\n[recording]\ndirectory = "{logs}"\nqueue_max_records = {QUEUE_MAX_RECORDS}\n'
    )
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sup = Proc(["-m", "supervisor.cli", "run", "--config", str(fleet), "--listen", endpoint],
               tmp_path / "supervisor.log")  # fmt: skip
    sup.next_line(lambda s: "ready" in s, 90.0)
    with zenoh.open(client(endpoint)) as session:
        side = DroneSide(session, tmp_path, DRONES).start()
        try:
            assert wait_for(lambda: all(len(side.accepted(d)) > 10 for d in DRONES), 20.0)
            writer_pid = int(str(_recording(session)["writer_pid"]))
            t0 = time.monotonic_ns()
            time.sleep(BASELINE_S)
            before = _recording(session)
            t1 = time.monotonic_ns()
            os.kill(writer_pid, signal.SIGSTOP)
            try:
                time.sleep(FROZEN_S)
                frozen = _recording(session)  # the supervisor answers while its writer hangs
                t2 = time.monotonic_ns()
            finally:
                os.kill(writer_pid, signal.SIGCONT)
            time.sleep(BASELINE_S)  # the writer takes what the queue and its socket still hold
        finally:
            side.close()
        after = _recording(session)
    assert sup.stop() == 0
    baseline_ms = max(side.uncommanded_ns(d, t0, t1) for d in DRONES) / MS
    frozen_ms = {d: side.uncommanded_ns(d, t1, t2) / MS for d in DRONES}
    result = audit_logs([logs])
    chain = result.report["hash_chain"]
    dropped_logged = sum(f["dropped_by_recorder"] for f in chain["files"])
    print(
        f"\nfrozen writer: {frozen['dropped']} records dropped while it was frozen for "
        f"{FROZEN_S:.0f} s ({after['dropped']} in all, {after['enqueued']} enqueued); longest "
        f"a drone waited for its limited command: {baseline_ms:.0f} ms before, "
        f"{max(frozen_ms.values()):.0f} ms while it was frozen (TTL {TTL_NS / MS:.0f} ms); "
        f"audit {result.verdict}: {'; '.join(result.reasons)}; "
        f"drop runs {result.report['command_compliance']['drop_runs']}"
    )
    # no drone was left uncommanded for as long as its shim's TTL: none hovered for it
    assert all(ms < TTL_NS / MS for ms in frozen_ms.values()), frozen_ms
    assert int(str(frozen["enqueued"])) > int(str(before["enqueued"]))
    # the freeze outlasted the queue: records were dropped and counted, the writer kept
    assert int(str(frozen["dropped"])) > int(str(before["dropped"])) == 0
    assert after["writer_restarts"] == 0 and after["writer_pid"] == writer_pid
    # status said the writer had gone silent while it was frozen, and not once it resumed
    assert float(str(frozen["writer_silent_s"])) >= FROZEN_S - 1.0
    assert float(str(after["writer_silent_s"])) < FROZEN_S - 1.0
    # the log says so, and is otherwise sound: the run of drops is marked, and outside it
    # every decision is reproduced from the logged inputs and the run's resync, within its cap
    assert dropped_logged == after["dropped"]
    assert result.verdict == "WARN", result.reasons
    assert f"{dropped_logged} records dropped by the recorder (queue full)" in result.reasons
    cc = result.report["command_compliance"]
    runs = cc["drop_runs"]
    assert runs["marked"] and runs["runs"] == after["drop_runs"] >= 1  # status says so too
    assert cc["recomputed_different"] == runs["recomputed_different_inside"]
    assert cc["violations"] == runs["violations_inside"] and cc["over_logged_cap"] == 0
    assert chain["ok"]
    # the streams' gaps are the recorder's: each lies inside the run of drops
    gaps = result.report["gaps"]
    assert gaps["count"] > 0 and gaps["in_drop_runs"] == gaps["count"]
