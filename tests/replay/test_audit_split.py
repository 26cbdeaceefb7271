"""The audit's two processes: the head and the tail re-decide disjoint batches, and together
they give the one-process audit's report exactly, wherever the split falls."""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path
from unittest import mock

import pytest

import replay.audit.run as run
from replay.audit.run import AuditOptions, audit_logs
from replay.audit.tail_proc import RowBatch, TailJob, run_tail
from replay.compare import LOGGED_FIELDS, Recomputed, row_check
from replay.recompute import LogReplay, Visitor
from replay.split import Split, head_fraction
from supervisor.recording import schemas
from tests.replay.conftest import SCENARIO, audit_cli
from tests.replay.tamper import rewrite, topic_index


def _report(paths: list[Path], two: bool) -> str:
    """The report of one process, or of the split audit with the tail run in this process
    after the head (`TailJob(fork=False)`: the same rows, checks and pairing as a forked
    child's, and independent of whether this test process may fork; the real fork is tested
    in fresh processes below)."""
    with mock.patch.object(run, "TailJob", functools.partial(TailJob, fork=False)):
        res = audit_logs(paths, AuditOptions(chain_process=two))
    assert res.processes == 1
    return json.dumps(res.report, default=repr)


def _edit_decision(target: int):  # type: ignore[no-untyped-def]
    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        m = schemas.DecisionMsg.FromString(data)
        m.force_cap_mps += 0.25  # one field of one logged row
        return m.SerializeToString()

    return edit


@pytest.mark.parametrize("fraction", [0.0, 0.13, 0.5, 0.77, 1.0])
def test_split_anywhere_gives_the_one_process_report(
    monkeypatch: pytest.MonkeyPatch, fraction: float
) -> None:
    size = SCENARIO.stat().st_size
    monkeypatch.setattr(run, "_split_at_bytes", lambda paths: round(fraction * size))
    assert _report([SCENARIO], True) == _report([SCENARIO], False)


@pytest.mark.parametrize("nth", [30, 450])  # a row the head re-decides, one the tail does
def test_a_changed_decision_is_found_on_either_side(tmp_path: Path, nth: int) -> None:
    out = tmp_path / "edited.mcap"
    rewrite(SCENARIO, out, _edit_decision(topic_index(SCENARIO, "/drone/d01/decision", nth)))
    two = audit_logs([out], AuditOptions(chain_process=True)).report
    one = audit_logs([out], AuditOptions(chain_process=False)).report
    assert json.dumps(two, default=repr) == json.dumps(one, default=repr)
    cmd = two["command_compliance"]
    assert cmd["recomputed_different"] == 1 and two["verdict"] == "FAIL"
    (ex,) = cmd["mismatch_examples"]
    assert list(ex["fields"]) == ["force_cap_mps"]


def test_the_tail_re_decides_only_its_batches() -> None:
    size = SCENARIO.stat().st_size
    batches: list[RowBatch] = []
    chain = run_tail([str(SCENARIO)], None, size // 2, batches.append)
    n = sum(len(caps) for caps, _ in batches)
    assert chain.ok and 0 < n < 1500
    assert all(not diffs and None not in caps for caps, diffs in batches)  # all reproduced

    class Head(Visitor):
        decided = delegated = 0

        def on_decision(self, logged, rec, core) -> None:  # type: ignore[no-untyped-def]
            self.decided += 1

        def on_delegated(self, logged, core) -> None:  # type: ignore[no-untyped-def]
            self.delegated += 1

    head = Head()
    LogReplay([SCENARIO], split=Split(size // 2, "head")).run(head)
    assert head.delegated == n and head.decided + head.delegated == 1500


def test_head_fraction_stays_inside_the_log() -> None:
    for n in (0, 1, 3, 20, 100, 1000):
        assert 0.0 < head_fraction(n) < 1.0


def test_row_check_finds_a_one_field_difference() -> None:
    class Rows(Visitor):
        def __init__(self) -> None:
            self.rows: list[tuple[object, Recomputed]] = []

        def on_decision(self, logged, rec, core) -> None:  # type: ignore[no-untyped-def]
            if rec is not None and len(self.rows) < 40:
                self.rows.append((logged, rec))

    v = Rows()
    LogReplay([SCENARIO]).run(v)
    for logged, rec in v.rows:
        cap, diff = row_check(logged, LOGGED_FIELDS(logged), rec)
        assert diff == {} and cap == logged.cap_mps
        changed = schemas.DecisionMsg.FromString(logged.SerializeToString())
        changed.limited_velocity_mps.y += 1e-12
        _, diff = row_check(changed, LOGGED_FIELDS(changed), rec)
        assert diff is not None and list(diff) == ["limited_velocity_mps.y"]
    assert row_check(v.rows[0][0], LOGGED_FIELDS(v.rows[0][0]), None) == (None, None)


def test_a_failing_pass_stops_the_second_process(monkeypatch: pytest.MonkeyPatch) -> None:
    import multiprocessing

    def broken(self: LogReplay, visitor: Visitor) -> None:
        raise RuntimeError("the pass failed")

    monkeypatch.setattr(LogReplay, "run", broken)
    with pytest.raises(RuntimeError, match="the pass failed"):
        audit_logs([SCENARIO], AuditOptions(chain_process=True))
    assert multiprocessing.active_children() == []


def test_without_a_safe_fork_the_audit_runs_in_one_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import replay.audit.tail_proc as tail_proc

    monkeypatch.setattr(tail_proc.threading, "active_count", lambda: 2)  # a thread running
    job = tail_proc.TailJob([SCENARIO], None, 1000)
    assert not job.started and not job.runs
    res = audit_logs([SCENARIO], AuditOptions(chain_process=True))
    assert res.processes == 1
    assert json.dumps(res.report, default=repr) == _report([SCENARIO], False)


@pytest.mark.parametrize("log", ["scenario", "edited"])
def test_the_cli_forks_a_second_process_with_the_same_verdict(log: str, tmp_path: Path) -> None:
    """The real fork, in a fresh `fleetsafe audit` process (pytest's own threads rule it out
    in-process): two processes and one give the same JSON verdict and exit code."""
    path = SCENARIO
    if log == "edited":  # one row edited where the tail re-decides it: FAIL, exit code 1
        path = tmp_path / "edited.mcap"
        rewrite(SCENARIO, path, _edit_decision(topic_index(SCENARIO, "/drone/d01/decision", 450)))
    runs = {n: audit_cli(path, n) for n in ("1", "2")}
    assert runs["1"] == runs["2"]
    assert runs["1"][0] == (0 if log == "scenario" else 1)


# In a fresh process: zenoh imported, no session yet; then the race provoked on purpose. The
# guard is asked from *inside* zenoh.open, before it returns (when zenoh's runtime threads may
# not exist yet), and the thread check is blinded (a pattern that matches no thread), so only
# the process-wide flag set by the project's opener can refuse the fork.
_RACE = """
import json, re, sys
from pathlib import Path
import zenoh
import replay.audit.tail_proc as tp
from supervisor.zenoh_session import open_session
log = Path(sys.argv[1])
out = {"before": tp.fork_is_safe()}
probe = tp.TailJob([log], None, log.stat().st_size // 2)
out["forked_before"] = probe.forked
probe.finish()
tp._ZENOH_THREAD = re.compile(r"(?!)")  # zenoh's threads invisible, whatever they are
real_open = zenoh.open
def racing_open(conf):
    out["inside_open"] = tp.fork_is_safe()
    return real_open(conf)
zenoh.open = racing_open
c = zenoh.Config()
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
with open_session(c):
    out["during"] = tp.fork_is_safe()
    job = tp.TailJob([log], None, log.stat().st_size // 2)
    out["forked_during"] = job.forked
    rows, chain = job.finish()
    out["tail_rows"] = sum(len(caps) for caps, _ in rows)
    out["chain_ok"] = chain.ok
out["after"] = tp.fork_is_safe()
print(json.dumps(out))
"""


def test_no_fork_once_a_zenoh_session_is_opened_whatever_threads_are_visible() -> None:
    """The fork guard refuses from the moment a session is being opened through the project's
    opener, even while zenoh's runtime threads are not (yet) visible, and for good after it
    closes; before any session, with zenoh imported, it forks."""
    out = subprocess.run(
        [sys.executable, "-c", _RACE, str(SCENARIO)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["before"] is True and got["forked_before"] is True
    assert got["inside_open"] is False
    assert got["during"] is False and got["forked_during"] is False
    assert got["after"] is False
    assert got["tail_rows"] > 0 and got["chain_ok"] is True  # the tail ran here, in one process


def test_no_fork_once_a_directly_opened_zenoh_session_has_run() -> None:
    """A session opened with zenoh.open itself, not through the project's opener: its runtime
    threads outlive it and are invisible to `threading`; the guard sees them in /proc."""
    code = (
        "import json, time, zenoh\n"
        "from replay.audit.tail_proc import zenoh_runtime_running as z\n"
        "before = z()\n"
        "c = zenoh.Config()\n"
        "c.insert_json5('scouting/multicast/enabled', 'false')\n"
        "c.insert_json5('listen/endpoints', '[\"tcp/127.0.0.1:0\"]')\n"
        "with zenoh.open(c):\n"
        "    time.sleep(0.5)\n"
        "    during = z()\n"
        "print(json.dumps([before, during, z()]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [False, True, True]


@pytest.mark.parametrize("nth", [None, 30, 450])
def test_stacked_re_decisions_give_the_one_at_a_time_report(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, nth: int | None
) -> None:
    """The audit re-decides logged batches 50 at a time (`decide_instants`): same report as one
    batch per call, on the scenario and with one logged row edited early or late."""
    path = SCENARIO
    if nth is not None:
        path = tmp_path / "edited.mcap"
        rewrite(SCENARIO, path, _edit_decision(topic_index(SCENARIO, "/drone/d01/decision", nth)))
    stacked = _report([path], False)
    monkeypatch.setattr(run, "STACK_BATCHES", 1)
    assert _report([path], False) == stacked
    if nth is not None:
        assert json.loads(stacked)["command_compliance"]["recomputed_different"] == 1
