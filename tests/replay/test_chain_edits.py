"""Edited logs fail the audit: edits only the hash chain can see fail it through the chain, and
a stale command answered with motion fails it through the stale-episode check.

A decision's `reason` text is recorded for the auditor but not re-derived by the comparison of
re-decisions, so a forger who rewrites it passes every other check: the logged outputs are
within their caps, every decision is reproduced from the logged inputs. The chain (and only
the chain) must catch it, in the body of a log and in its tail after the last periodic
checkpoint (covered only by the checkpoint written on close).
"""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader

from replay.audit.run import AuditResult, audit_logs
from replay.scenario import ScenarioSpec, record_scenario
from supervisor.recording import schemas
from tests.replay.conftest import SCENARIO
from tests.replay.tamper import rewrite

START_NS = 1_765_600_000_000_000_000


def _topics(path: Path) -> list[str]:
    with open(path, "rb") as f:
        return [ch.topic for _s, ch, _m in make_reader(f).iter_messages(log_time_order=False)]


def _edit_reason(target: int):  # type: ignore[no-untyped-def]
    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        assert topic.endswith("/decision"), topic
        m = schemas.DecisionMsg.FromString(data)
        m.reason = "nothing near (edited)"
        return m.SerializeToString()

    return edit


def _fails_through_the_chain_only(result: AuditResult) -> None:
    rep = result.report
    assert result.verdict == "FAIL", result.reasons
    assert not rep["hash_chain"]["ok"]
    fails = [r for r in result.reasons if "the hash chain is broken" in r]
    assert fails, result.reasons
    # nothing else would have failed it: every output within its cap, every decision
    # reproduced, every stale episode answered conservatively, every record decodes
    cmd = rep["command_compliance"]
    assert cmd["violations"] == 0 and cmd["recomputed_different"] == 0
    assert rep["stale_inputs"]["all_handled"] and rep["undecodable_records"]["count"] == 0
    assert rep["errors"] == []


def test_clean_logs_pass_the_chain() -> None:
    rep = audit_logs([SCENARIO]).report
    assert rep["hash_chain"]["ok"]


def test_an_edited_decision_record_fails_the_audit_through_the_chain(tmp_path: Path) -> None:
    topics = _topics(SCENARIO)
    target = [i for i, t in enumerate(topics) if t.endswith("/decision")][100]
    edited = tmp_path / "edited.mcap"
    rewrite(SCENARIO, edited, _edit_reason(target))
    _fails_through_the_chain_only(audit_logs([edited]))


def test_an_edited_tail_after_the_last_periodic_checkpoint_fails_the_audit(
    tmp_path: Path,
) -> None:
    """1.3 s recorded with flushes every 0.5 s: the last 0.3 s of decisions are covered only by
    the checkpoint written when the file was closed."""
    log = record_scenario(tmp_path / "rec", ScenarioSpec(n_drones=2, faults=False), 1.3, START_NS)
    clean = audit_logs([log])
    assert clean.report["hash_chain"]["ok"] and clean.verdict == "PASS", clean.reasons
    topics = _topics(log)
    checkpoints = [i for i, t in enumerate(topics) if t == "/fleetsafe/checkpoint"]
    last_decision = max(i for i, t in enumerate(topics) if t.endswith("/decision"))
    assert checkpoints[-2] < last_decision < checkpoints[-1]  # in the tail, after the last flush
    edited = tmp_path / "edited.mcap"
    rewrite(log, edited, _edit_reason(last_decision))
    _fails_through_the_chain_only(audit_logs([edited]))


def test_a_stale_command_answered_with_motion_fails_the_audit(tmp_path: Path) -> None:
    """The scenario's d01 planner is silent from 8.0 s; at 8.3 s its command is stale and the
    logged output is zero. A log where it moved instead fails: the stale episode was not
    answered conservatively (and the output exceeds its zero cap)."""
    topics = _topics(SCENARIO)
    target = [i for i, t in enumerate(topics) if t == "/drone/d01/decision"][415]  # 8.30 s

    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        m = schemas.DecisionMsg.FromString(data)
        assert m.binding == "command_stale" and m.limited_velocity_mps.x == 0.0, m
        m.limited_velocity_mps.x = 0.5
        return m.SerializeToString()

    edited = tmp_path / "moved.mcap"
    rewrite(SCENARIO, edited, edit)
    result = audit_logs([edited])
    assert result.verdict == "FAIL"
    assert not result.report["stale_inputs"]["all_handled"]
    assert any("stale-input episode was not answered" in r for r in result.reasons)
