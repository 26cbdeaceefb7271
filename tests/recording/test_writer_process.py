"""The service's recorder placement: the writer in a process of its own.

It writes the same records as the in-process writer; a writer killed mid-run is restarted, the
loss is counted and recorded, and the new file audits on its own; a SIGKILL of the supervisor
takes the writer with it and loses at most what the last flush had not written.
"""

from __future__ import annotations

import gc
import json
import os
import pickle
import resource
import signal
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from replay.audit.run import audit_logs
from replay.reader import LogReader
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import ManualClock, SystemClock
from supervisor.heap import GEN0_THRESHOLD
from supervisor.recording import schemas, transfer
from supervisor.recording.config import RecorderConfig
from supervisor.recording.encoding import CHECKPOINT_TOPIC, GAP_TOPIC, RESYNC_TOPIC, SESSION_TOPIC
from supervisor.recording.recorder import Recorder
from supervisor.service import proc_cpu
from supervisor.service.config import FleetConfig, parse_config
from supervisor.service.process import SupervisorProcess, free_port
from supervisor.wire import keys
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000


def _records(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log_time_ns, data) of every record but the checkpoints (their stamps follow
    the writer's own timing) and the Session record (it names the directory)."""
    with open(path, "rb") as f:
        return [
            (m[0], m[2], m[4])
            for m in LogReader(f).messages()
            if m[0] not in (CHECKPOINT_TOPIC, SESSION_TOPIC)
        ]


def test_the_writer_process_writes_what_the_writer_thread_writes(tmp_path: Path) -> None:
    files = {}
    for placement in ("thread", "process"):
        clock = ManualClock(START_NS)
        fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=True), START_NS)
        cfg = RecorderConfig(directory=tmp_path / placement)
        rec = Recorder(cfg, fleet.session_info(), clock, session_id="same", placement=placement)
        for k in range(150):
            clock.set(START_NS + k * PERIOD_NS)
            fleet.step(rec, clock.now_ns())
        rec.close()
        assert rec.stats().dropped == 0 and rec.stats().error is None
        (files[placement],) = rec.stats().files
    thread, process = _records(files["thread"]), _records(files["process"])
    assert len(thread) > 400
    assert process == thread


def test_a_killed_writer_is_restarted_and_its_loss_recorded(tmp_path: Path) -> None:
    clock = SystemClock()
    start = clock.now_ns()
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), start)
    cfg = RecorderConfig(directory=tmp_path, flush_interval_s=0.2)
    rec = Recorder(cfg, fleet.session_info(), clock, placement="process")
    first_pid = rec.health()["writer_pid"]
    assert isinstance(first_pid, int)
    for k in range(120):  # 2.4 s at 50 Hz, the writer killed after 1 s
        fleet.step(rec, clock.now_ns())
        time.sleep(0.02)
        if k == 50:
            os.kill(first_pid, signal.SIGKILL)
    rec.close()
    health, stats = rec.health(), rec.stats()  # after close: the restart may take a second
    print(f"\nwriter killed: {stats.lost_with_writer} items lost, restarts {stats.writer_restarts}")
    assert stats.writer_restarts == 1 and health["writer_pid"] != first_pid
    assert stats.error is None
    first, second = stats.files
    assert first.name.endswith("-00000.mcap") and second.name.endswith("-00001.mcap")
    # the restarted writer says what was lost, then audits on its own: every decision in it
    # re-derives from the inputs it holds (the last input of every key is logged again)
    with open(second, "rb") as f:
        gaps = [m for m in LogReader(f).messages() if m[0] == GAP_TOPIC]
    assert len(gaps) == 1
    alone = audit_logs([second])
    cc = alone.report["command_compliance"]
    assert cc["decisions"] > 100
    assert cc["recomputed_different"] == 0 and cc["violations"] == 0, alone.reasons
    assert alone.report["hash_chain"]["ok"], alone.report["hash_chain"]
    # the dead writer's file is cut, never mistaken for a complete one
    both = audit_logs([first, second])
    assert both.verdict == "WARN", both.reasons  # cut and dropped: warnings, no FAIL
    assert any("cut at byte" in r for r in both.reasons), both.reasons
    # the restarted file continues from the dead writer's last flushed checkpoint: its link is
    # not checked against the cut file's unverified tail
    assert both.report["hash_chain"]["files"][1]["broken_at_record"] is None
    assert both.report["hash_chain"]["files"][1]["dropped_by_recorder"] == stats.dropped


def test_a_writer_killed_while_frozen_restarts_from_every_input_the_service_met(
    tmp_path: Path,
) -> None:
    """A writer that hangs (SIGSTOP: the queue fills, inputs are dropped) and then dies. The
    restarted writer's file audits alone: its Snapshot holds the inputs the service met last,
    dropped ones included, and the decision thread's resync of every key follows; only the
    decisions queued before that resync (the restart's run, from the file's RecorderGap) may
    differ, and every decision after it is reproduced."""
    clock = SystemClock()
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), clock.now_ns())
    cfg = RecorderConfig(directory=tmp_path, flush_interval_s=0.2, queue_max_records=16)
    rec = Recorder(cfg, fleet.session_info(), clock, placement="process")
    first_pid = rec.health()["writer_pid"]
    assert isinstance(first_pid, int)
    dropped_frozen = 0
    for k in range(320):  # 6.4 s at 50 Hz: frozen at 0.8 s (its socket fills), killed at 3.8 s
        fleet.step(rec, clock.now_ns())
        time.sleep(0.02)
        if k == 40:
            os.kill(first_pid, signal.SIGSTOP)
        if k == 190:
            dropped_frozen = rec.stats().dropped
            os.kill(first_pid, signal.SIGKILL)
    rec.close()
    stats = rec.stats()
    print(f"\nwriter frozen then killed: {dropped_frozen} dropped while frozen, "
          f"{stats.lost_with_writer} lost with it, restarts {stats.writer_restarts}")  # fmt: skip
    assert dropped_frozen > 0 and stats.writer_restarts == 1 and stats.error is None
    first, second = stats.files
    with open(second, "rb") as f:
        resyncs = [m for m in LogReader(f).messages() if m[0] == RESYNC_TOPIC]
    assert resyncs and len(schemas.RecorderResyncMsg.FromString(resyncs[0][4]).entries) >= 6
    alone = audit_logs([second])
    cc = alone.report["command_compliance"]
    runs = cc["drop_runs"]
    print(f"restarted file alone: {cc['decisions']} decisions, {runs['decisions_inside']} "
          f"inside the restart's run, {cc['recomputed_different']} not reproduced")  # fmt: skip
    # the restart's start takes a second or two on a loaded box: decisions after it all the same
    assert cc["decisions"] > runs["decisions_inside"] + 30 and runs["runs"] >= 1
    assert cc["recomputed_different"] == runs["recomputed_different_inside"], alone.reasons
    assert cc["violations"] == runs["violations_inside"], alone.reasons
    assert alone.verdict == "WARN", alone.reasons
    both = audit_logs([first, second])
    cc = both.report["command_compliance"]
    assert cc["recomputed_different"] == cc["drop_runs"]["recomputed_different_inside"]
    assert both.verdict == "WARN", both.reasons


def test_a_writer_process_whose_writes_are_refused_is_replaced_and_says_why(
    tmp_path: Path,
) -> None:
    """The writer process's writes refused by the kernel (its file-size limit lowered under it,
    as a full disk refuses them): it ends, saying why, and the next writer goes on."""
    clock = SystemClock()
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), clock.now_ns())
    cfg = RecorderConfig(directory=tmp_path, flush_interval_s=0.1)
    rec = Recorder(cfg, fleet.session_info(), clock, placement="process")
    first_pid = rec.health()["writer_pid"]
    assert isinstance(first_pid, int)
    for k in range(150):
        fleet.step(rec, clock.now_ns())
        time.sleep(0.02)
        if k == 50:
            _, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
            resource.prlimit(first_pid, resource.RLIMIT_FSIZE, (4096, hard))
    rec.close()
    health, stats = rec.health(), rec.stats()
    print(f"\nwriter's writes refused: {health['last_writer_failure']}; "
          f"{stats.lost_with_writer} lost, restarts {stats.writer_restarts}")  # fmt: skip
    assert stats.writer_restarts == 1 and health["writer_pid"] != first_pid
    assert "the writer failed: OSError: [Errno 27] File too large" in str(
        health["last_writer_failure"]
    )
    assert stats.error is None
    result = audit_logs(list(stats.files))
    assert result.verdict == "WARN", result.reasons


def _recording_supervisor(sid: str, directory: Path, flush_interval_s: float) -> FleetConfig:
    """A supervisor of drones d1 and d2 and source cam on a free loopback port, recording into
    `directory`, its writer a process of its own."""
    return parse_config(
        {
            "supervisor_id": sid,
            "drones": [{"id": "d1"}, {"id": "d2"}],
            "sources": [{"id": "cam"}],
            "zenoh": {"listen": [f"tcp/127.0.0.1:{free_port()}"]},
            "recording": {"directory": str(directory), "flush_interval_s": flush_interval_s},
        },
        "<test>",
    )


def _serve(session: Any, seconds: float, heartbeat: bool = False) -> None:
    """Poses and commands for drones d1 and d2 every 20 ms for `seconds`, and with `heartbeat`
    an empty detection frame from source cam each time."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        now = time.time_ns()
        for d in ("d1", "d2"):
            pose = {
                "stamp_ns": now,
                "position_m": [5.0, 5.0, 1.2],
                "orientation_wxyz": [1, 0, 0, 0],
                "velocity_mps": [0, 0, 0],
            }
            session.put(keys.pose(d), json.dumps(pose))
            cmd = {"stamp_ns": now, "velocity_mps": [1.0, 0.0, 0.0]}
            session.put(keys.cmd_vel(d), json.dumps(cmd))
        if heartbeat:
            session.put(keys.detections("cam"), json.dumps({"stamp_ns": now, "persons": []}))
        time.sleep(0.02)


def test_sigkill_of_the_supervisor_takes_its_writer_and_bounds_the_loss(tmp_path: Path) -> None:
    config = _recording_supervisor("kill", tmp_path / "logs", flush_interval_s=0.5)
    with SupervisorProcess(config) as sp:
        session = sp.open_client()
        try:
            writer_pid = sp.status()["recording"]["writer_pid"]
            _serve(session, 2.0, heartbeat=True)
            assert sp.proc is not None
            os.kill(sp.proc.pid, signal.SIGKILL)
            sp.proc.wait(10)
            # taken once it is dead: a time read just before the kill could precede the
            # supervisor's last records by as long as this process was preempted in between
            # (5.7 ms once, 18 Dec), so the loss is measured from here, an upper bound
            dead_ns = time.time_ns()
        finally:
            session.close()
    for _ in range(100):  # the writer dies with its parent (PR_SET_PDEATHSIG)
        try:
            os.kill(writer_pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        raise AssertionError(f"writer {writer_pid} outlived its supervisor")
    (log,) = sorted((tmp_path / "logs").glob("*.mcap"))
    with open(log, "rb") as f:
        reader = LogReader(f)
        n = sum(1 for _ in reader.messages())
    rep = reader.report
    assert n > 100 and rep.last_log_time_ns is not None
    loss_s = (dead_ns - rep.last_log_time_ns) / 1e9
    print(f"\nSIGKILL of the supervisor: last recorded stamp {loss_s:.3f} s before its death")
    assert 0.0 <= loss_s <= 1.0
    result = audit_logs([log])
    assert result.report["hash_chain"]["ok"], result.report["hash_chain"]
    assert result.report["command_compliance"]["recomputed_different"] == 0
    if rep.complete:
        # The kernel closes a dying process's sockets before it sends the death signal, so
        # now and then the writer reads the end of its socket first and finishes the file as
        # a stop would (18 Dec: 12 ms lost, footer written): a whole file, nothing to warn of
        assert result.verdict == "PASS", result.reasons
    else:  # the usual end: cut, warned of, nothing failed
        assert result.verdict == "WARN", result.reasons
        assert any("cut at byte" in r or "no footer" in r for r in result.reasons)


def test_the_writer_process_sets_its_collector_as_the_decision_process_does(
    tmp_path: Path,
) -> None:
    """Once its log is open, the writer process freezes its start-up heap and raises its
    youngest generation's threshold (`heap.freeze_startup_heap`); a writer thread leaves its
    host process's collector alone."""
    ours, theirs = socket.socketpair()
    code = (
        "import gc, sys; from supervisor.recording import writer_loop; "
        "writer_loop.process_main(int(sys.argv[1]), int(sys.argv[2])); "
        "print(gc.get_threshold()[0], gc.get_freeze_count() > 0)"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(theirs.fileno()), str(os.getpid())],
        pass_fds=(theirs.fileno(),),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        text=True,
    )
    theirs.close()
    conn = Connection(ours.detach())
    try:
        fleet = SyntheticFleet(ScenarioSpec(n_drones=1), START_NS)
        cfg = RecorderConfig(directory=tmp_path / "process")
        setup = (cfg.model_dump_json(), fleet.session_info(), "s", START_NS, None)
        conn.send_bytes(pickle.dumps(setup))
        assert transfer.loads(conn.recv_bytes())[0] == "ready"
        conn.send_bytes(transfer.dumps(("S", START_NS, 0)))
        assert transfer.loads(conn.recv_bytes())[0] == "closed"
        out, _ = proc.communicate(timeout=30)
    finally:
        conn.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.split() == [str(GEN0_THRESHOLD), "True"]

    before = gc.get_threshold()
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=1), START_NS)
    cfg = RecorderConfig(directory=tmp_path / "thread")
    rec = Recorder(cfg, fleet.session_info(), clock, session_id="t", placement="thread")
    fleet.step(rec, clock.now_ns())
    rec.close()
    assert gc.get_threshold() == before


def test_status_counts_the_cpu_of_the_supervisor_and_of_its_writer(tmp_path: Path) -> None:
    """`cpu` in status: the supervisor process's CPU and its writer process's, counters that
    grow while commands are served, from which CPU per served command follows."""
    config = _recording_supervisor("cpu", tmp_path / "logs", flush_interval_s=0.2)
    with SupervisorProcess(config) as sp:
        session = sp.open_client()
        try:
            _serve(session, 0.5)
            first = sp.status()
            _serve(session, 1.0)
            second = sp.status()
            writer_pid = second["recording"]["writer_pid"]
            assert isinstance(writer_pid, int)
            writer_now_s = proc_cpu.cpu_s(writer_pid)  # read after the status: at least as much
        finally:
            session.close()
    a, b = first["cpu"], second["cpu"]
    assert b["cores"] == os.cpu_count()
    assert 0.0 < a["process_s"] < b["process_s"]
    assert 0.0 < a["writer_s"] < b["writer_s"] <= writer_now_s
    served = second["loop"]["commands_served"] - first["loop"]["commands_served"]
    assert served > 50  # 2 drones at 50 Hz for 1 s, less what the loop superseded
    per_command_us = (
        1e6 * (b["process_s"] + b["writer_s"] - a["process_s"] - a["writer_s"]) / served
    )
    assert 0.0 < per_command_us < float("inf")


def test_fleetsafe_status_reads_the_load_and_its_cpu_from_a_running_supervisor(
    tmp_path: Path,
) -> None:
    """`fleetsafe status --every`: its first read averages since the start, the next one gives
    the rates since the first, CPU per served command split between supervisor and writer."""
    config = _recording_supervisor("watched", tmp_path / "logs", flush_interval_s=0.2)
    with SupervisorProcess(config) as sp:
        session = sp.open_client()
        try:
            _serve(session, 0.3)
            watcher = subprocess.Popen(
                [sys.executable, "-m", "supervisor.cli", "status", "--connect",
                 config.zenoh.listen[0], "--every", "0.8", "--count", "2", "--json"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            _serve(session, 2.5)
            out, err = watcher.communicate(timeout=60)
        finally:
            session.close()
    assert watcher.returncode == 0, err
    first, second = (json.loads(line) for line in out.strip().splitlines())
    assert first["supervisor_id"] == second["supervisor_id"] == "watched"
    assert first["since_start"] and not second["since_start"]
    assert 0.7 < second["window_s"] < 5.0 and second["drones"] == 2
    assert 50 < second["served_per_s"] < 150  # 2 drones at 50 Hz
    assert second["process_us_per_cmd"] > 0 and second["writer_us_per_cmd"] > 0
    assert second["cores"] > 0 and second["hovering"] == 0 and second["dropped"] == 0
