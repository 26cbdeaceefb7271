"""A record that does not parse with the log's own schema FAILs the audit, named, in one process
or two; replay and play skip it and say so. None of them stops at it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from replay.audit.run import AuditOptions, audit_logs
from replay.audit.text import summary
from replay.play import PlayStats, inputs
from replay.rerun_core import replay_logs
from tests.replay.conftest import SCENARIO
from tests.replay.tamper import rewrite, topic_index

GARBAGE = b"\xff\xff\xff"  # a field tag with no end: no protobuf message parses it


def _garbled(tmp_path: Path, topic: str, nth: int) -> Path:
    target = topic_index(SCENARIO, topic, nth)
    out = tmp_path / "garbled.mcap"
    rewrite(SCENARIO, out, lambda i, _t, data: GARBAGE if i == target else data)
    return out


@pytest.mark.parametrize(
    "topic", ["/drone/d01/decision", "/drone/d01/pose", "/drone/d02/cmd_vel", "/detections/cam"]
)
def test_an_undecodable_record_fails_the_audit_and_is_named(tmp_path: Path, topic: str) -> None:
    log = _garbled(tmp_path, topic, 40)
    one = audit_logs([log], AuditOptions(chain_process=False))
    two = audit_logs([log], AuditOptions(chain_process=True))
    assert json.dumps(one.report, default=repr) == json.dumps(two.report, default=repr)
    rep = one.report
    assert one.verdict == "FAIL"
    assert "1 records do not decode with the log's own schemas" in one.reasons
    (ex,) = rep["undecodable_records"]["examples"]
    assert ex["topic"] == topic and ex["schema"].startswith("fleetsafe.log.")
    assert "do not decode" in summary(rep) and topic in summary(rep)
    # the rest of the log was still audited: every other decision is there
    total = audit_logs([SCENARIO]).report["command_compliance"]["decisions"]
    lost = 1 if topic.endswith("/decision") else 0
    assert rep["command_compliance"]["decisions"] == total - lost


def test_an_undecodable_checkpoint_breaks_the_chain_with_its_reason(tmp_path: Path) -> None:
    log = _garbled(tmp_path, "/fleetsafe/checkpoint", 3)
    res = audit_logs([log])
    (f,) = res.report["hash_chain"]["files"]
    assert res.verdict == "FAIL" and any("does not decode" in p for p in f["problems"])


def test_replay_and_play_skip_it_and_say_so(tmp_path: Path) -> None:
    log = _garbled(tmp_path, "/drone/d01/pose", 40)
    result = replay_logs([log])
    assert result.undecodable == 1 and not result.ok
    assert any("/drone/d01/pose" in e for e in result.errors)
    stats = PlayStats()
    n = sum(1 for _ in inputs([log], stats))
    assert stats.undecodable == 1 and n == sum(1 for _ in inputs([SCENARIO])) - 1
