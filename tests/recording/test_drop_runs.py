"""Runs of records a full queue dropped are marked in the log, and each ends with a resync of
the inputs it took (supervisor/recording/drop_runs.py). The audit recomputes every decision
outside the runs exactly, so a decision it cannot reproduce there fails even in a log with
drops; inside a run it is a warning, as the log lacks inputs it was decided on."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import pytest

import replay.audit.run as run
from replay.audit import html
from replay.audit.compliance import CommandCompliance
from replay.audit.run import AuditOptions, audit_logs
from replay.audit.tail_proc import TailJob
from replay.audit.text import summary
from replay.reader import LogMessage, LogReader
from replay.recompute import LogReplay
from replay.rerun_core import replay_logs
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import ManualClock
from supervisor.recording import schemas, transfer
from supervisor.recording.config import RecorderConfig
from supervisor.recording.encoding import DROPS_TOPIC, RESYNC_TOPIC
from supervisor.recording.recorder import Recorder
from supervisor.recording.writer import LogWriter
from tests.recording.slow_writer import slow_writer
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000
QUEUE = 16


def _log_with_drops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, **cfg: object) -> Recorder:
    """Three drones and their detector: 100 ticks faster than a writer slowed to 2 ms a record
    (a 16-record queue: records are dropped), then 150 ticks at the writer's pace (every tick
    flushed: the queue drains, the run ends)."""
    restore = slow_writer(monkeypatch)
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), START_NS)
    config = RecorderConfig(directory=tmp_path, queue_max_records=QUEUE, flush_interval_s=0.1,
                            writer="thread", **cfg)  # type: ignore[arg-type]  # fmt: skip
    rec = Recorder(config, fleet.session_info(), clock=clock)
    for k in range(250):
        if k == 100:
            restore()
        clock.set(START_NS + k * PERIOD_NS)
        fleet.step(rec, clock.now_ns())
        if k >= 100:
            assert rec.flush()
    rec.close()
    return rec


def _records(rec: Recorder, topic: str) -> list[LogMessage]:
    out: list[LogMessage] = []
    for path in rec.stats().files:
        with open(path, "rb") as f:
            out.extend(m for m in LogReader(f).messages() if m.topic == topic)
    return out


def test_each_run_of_drops_is_marked_and_ended_by_a_resync_of_its_inputs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rec = _log_with_drops(tmp_path, monkeypatch)
    begins = [schemas.RecorderDropsBeginMsg.FromString(m.data) for m in _records(rec, DROPS_TOPIC)]
    resyncs = [schemas.RecorderResyncMsg.FromString(m.data) for m in _records(rec, RESYNC_TOPIC)]
    dropped = rec.stats().dropped
    assert dropped > 0 and len(begins) >= 1 and len(resyncs) == len(begins)
    # each run says how many were dropped before it and at its end: the counts chain up
    assert begins[0].dropped_before == 0 and resyncs[-1].dropped_records == dropped
    for b, r in zip(begins, resyncs, strict=True):
        assert b.dropped_before < r.dropped_records and r.since_ns == b.stamp_ns <= r.stamp_ns
    for later, r in zip(begins[1:], resyncs, strict=False):
        assert later.dropped_before == r.dropped_records
    # a resync holds inputs as their own records would be, one per key at most of each kind
    entries = [e for r in resyncs for e in r.entries]
    assert entries and {e.schema for e in entries} <= {"Pose", "VelocityCommand", "Detections"}
    for r in resyncs:
        keys = [(e.topic, e.schema) for e in r.entries]
        assert len(keys) == len(set(keys))

    result = audit_logs(list(rec.stats().files))
    cc = result.report["command_compliance"]
    runs = cc["drop_runs"]
    assert runs["marked"] and runs["runs"] == len(begins)
    # every decision outside the runs is reproduced, and within its caps
    assert cc["recomputed_different"] == runs["recomputed_different_inside"]
    assert cc["violations"] == runs["violations_inside"] and cc["over_logged_cap"] == 0
    inside = runs["recomputed_different_inside"]
    print(f"\n{dropped} dropped in {runs['runs']} runs; {cc['decisions']} decisions, "
          f"{inside} not reproduced (inside the runs)")  # fmt: skip
    assert result.verdict == "WARN", result.reasons
    assert f"{dropped} records dropped by the recorder (queue full)" in result.reasons
    assert not any("outside the runs" in r for r in result.reasons)
    # the report says what the runs leave to the recomputation, in text and in HTML
    line = (f"runs of records dropped by the recorder: {len(begins)}, {len(resyncs)} resyncs "
            f"of their inputs; decisions inside them: {runs['decisions_inside']}")  # fmt: skip
    assert line in summary(result.report)
    assert line[1:] in html.render(result)
    # `fleetsafe replay` too: every difference lies inside a run
    replayed = replay_logs(list(rec.stats().files))
    assert replayed.decisions == cc["decisions"]
    assert replayed.n_diff == replayed.n_diff_in_drop_runs == cc["recomputed_different"]


def test_without_its_resync_the_decisions_after_a_run_are_not_reproduced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The resync is what makes the decisions after a run reproducible: replayed without it
    (the state then lacks the inputs the run took), some are not, outside any run: FAIL."""
    rec = _log_with_drops(tmp_path, monkeypatch)
    real_apply = LogReplay._apply_snapshot

    def snapshots_only(self: LogReplay, core, snap, schema: str, reader) -> None:  # type: ignore[no-untyped-def]
        if not schema.endswith(".RecorderResync"):
            real_apply(self, core, snap, schema, reader)

    monkeypatch.setattr(LogReplay, "_apply_snapshot", snapshots_only)
    result = audit_logs(list(rec.stats().files))
    cc = result.report["command_compliance"]
    outside = cc["recomputed_different"] - cc["drop_runs"]["recomputed_different_inside"]
    print(f"\nwithout the resync: {outside} decisions not reproduced outside the runs")
    assert outside > 0
    assert result.verdict == "FAIL"
    replayed = replay_logs(list(rec.stats().files))
    assert replayed.n_diff - replayed.n_diff_in_drop_runs == outside
    assert any("outside the runs of records the recorder dropped" in r for r in result.reasons)


def test_a_file_rotated_after_a_run_audits_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The writer's own snapshot takes in each resync: a file rotated after a run starts from
    the service's input state, and audited alone reproduces every decision outside the runs."""
    rec = _log_with_drops(tmp_path, monkeypatch, rotate_max_duration_s=1.0)
    files = list(rec.stats().files)
    assert len(files) >= 3 and _records(rec, RESYNC_TOPIC)
    # audited together, the session's drops are counted once, not once per file (each
    # checkpoint counts the session's drops so far): each file has its share
    together = audit_logs(files)
    shares = [f["dropped_by_recorder"] for f in together.report["hash_chain"]["files"]]
    assert sum(shares) == rec.stats().dropped > 0 and shares[0] > 0 and not any(shares[2:])
    assert f"{rec.stats().dropped} records dropped by the recorder (queue full)" in (
        together.reasons
    )
    for path in files:
        cc = audit_logs([path]).report["command_compliance"]
        if cc["decisions"]:
            assert cc["recomputed_different"] == cc["drop_runs"]["recomputed_different_inside"]


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.6, 0.9])
def test_the_split_audit_gives_the_one_process_report_around_a_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fraction: float
) -> None:
    """The audit's two processes (replay.split): the tail applies a resync it meets before
    its share as an input, and the head counts rows inside a run for both; the report is the
    one-process report wherever the split falls."""
    rec = _log_with_drops(tmp_path, monkeypatch)
    files = list(rec.stats().files)
    size = sum(p.stat().st_size for p in files)
    monkeypatch.setattr(run, "_split_at_bytes", lambda paths: round(fraction * size))
    monkeypatch.setattr(run, "TailJob", functools.partial(TailJob, fork=False))
    one, two = (audit_logs(files, AuditOptions(chain_process=c)) for c in (False, True))
    assert json.dumps(one.report, default=repr) == json.dumps(two.report, default=repr)
    assert one.report["command_compliance"]["drop_runs"]["runs"] >= 1


def test_a_file_rotated_inside_a_run_begins_inside_it(tmp_path: Path) -> None:
    """The writer rotates on its own clock, and may do so between a run's begin and its
    resync: the new file then restates the run's begin after its Snapshot, so that audited
    alone it knows its first decisions lie inside a run; audited with the file before, the
    run is still one run. A file rotated after the resync does not."""
    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    config = RecorderConfig(directory=tmp_path, rotate_max_duration_s=1e-9)  # at every flush
    w = LogWriter(config, fleet.session_info(), "rotated", START_NS, None)
    w.open_next(START_NS)
    (begin,) = transfer.unpack(transfer.drops_begin(START_NS + 1, 7))
    w.write(begin)
    assert w.maybe_rotate(START_NS + 3, 9)  # inside the run
    (resync,) = transfer.unpack(transfer.resync(START_NS + 4, 9, START_NS + 1, []))
    w.write(resync)
    assert w.maybe_rotate(START_NS + 5, 9)  # after it
    w.close(START_NS + 6, 9)
    topics = []
    for path in w.files:
        with open(path, "rb") as f:
            topics.append([m.topic for m in LogReader(f).messages()])
    assert topics[0].count(DROPS_TOPIC) == 1
    assert topics[1][2] == DROPS_TOPIC and topics[1].count(DROPS_TOPIC) == 1  # after Snapshot
    assert topics[1].index(RESYNC_TOPIC) > 2
    assert DROPS_TOPIC not in topics[2]
    c = CommandCompliance()
    for file_topics in topics:  # the audit's count over the three files: one run
        for t in file_topics:
            if t in (DROPS_TOPIC, RESYNC_TOPIC):
                c.on_recorder_drops(t == DROPS_TOPIC)
    assert c.drop_runs == 1 and c.drop_resyncs == 1 and not c.in_drop_run
