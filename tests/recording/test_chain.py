"""Editing, deleting or reordering one record makes the audit fail the hash chain."""

from __future__ import annotations

from pathlib import Path

import pytest

from replay.audit.run import AuditOptions, audit_logs
from supervisor.recording import schemas
from tests.replay.conftest import SCENARIO
from tests.replay.tamper import rewrite, topic_index


def _chain(path: Path, key: bytes | None = None) -> dict:
    return audit_logs([path], AuditOptions(key=key)).report["hash_chain"]


def test_untouched_log_verifies() -> None:
    chain = _chain(SCENARIO)
    assert chain["ok"]
    (f,) = chain["files"]
    assert f["closed_cleanly"] and f["unverified_tail_records"] == 0 and f["checkpoints"] > 10


def test_copy_without_changes_still_verifies(tmp_path: Path) -> None:
    """The tamper tool itself preserves everything the chain covers."""
    out = tmp_path / "copy.mcap"
    rewrite(SCENARIO, out, lambda i, t, d: d)
    assert _chain(out)["ok"]


def _edit_pose(target: int):
    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        m = schemas.PoseMsg.FromString(data)
        m.position_m.x += 0.5  # move the drone half a metre away from a person
        return m.SerializeToString()

    return edit


@pytest.mark.parametrize("change", ["edit", "delete", "reorder"])
def test_tampering_fails_the_chain(tmp_path: Path, change: str) -> None:
    target = topic_index(SCENARIO, "/drone/d01/pose", 120)
    out = tmp_path / f"{change}.mcap"
    if change == "edit":
        rewrite(SCENARIO, out, _edit_pose(target))
    elif change == "delete":
        rewrite(SCENARIO, out, lambda i, t, d: None if i == target else d)
    else:
        rewrite(SCENARIO, out, lambda i, t, d: d, swap=(target, target + 1))
    result = audit_logs([out])
    assert result.verdict == "FAIL"
    chain = result.report["hash_chain"]
    assert not chain["ok"]
    problems = chain["files"][0]["problems"]
    assert any("checkpoint" in p for p in problems), problems


def test_deleting_a_checkpoint_fails_the_chain(tmp_path: Path) -> None:
    target = topic_index(SCENARIO, "/fleetsafe/checkpoint", 5)
    out = tmp_path / "no-ckpt.mcap"
    rewrite(SCENARIO, out, lambda i, t, d: None if i == target else d)
    assert not _chain(out)["ok"]


def test_an_edited_profile_attachment_fails_the_audit(tmp_path: Path) -> None:
    """Raising a limit in the attached body-region table is caught by its logged sha256."""

    def loosen(name: str, data: bytes) -> bytes:
        if name == "body_regions/body_regions.toml":
            return data.replace(b"quasi_static_force_n = 140.0", b"quasi_static_force_n = 280.0")
        return data

    out = tmp_path / "profile.mcap"
    rewrite(SCENARIO, out, lambda i, t, d: d, attachment=loosen)
    assert out.read_bytes() != SCENARIO.read_bytes()
    result = audit_logs([out])
    assert result.verdict == "FAIL"
    assert any("does not match its sha256" in e for e in result.report["errors"])


@pytest.mark.parametrize("change", ["none", "edit"])
def test_chain_in_a_second_process_gives_the_same_verdict(tmp_path: Path, change: str) -> None:
    out = SCENARIO
    if change == "edit":
        out = tmp_path / "edit.mcap"
        rewrite(SCENARIO, out, _edit_pose(topic_index(SCENARIO, "/drone/d01/pose", 120)))
    inline = audit_logs([out]).report["hash_chain"]
    spawned = audit_logs([out], AuditOptions(chain_process=True)).report["hash_chain"]
    assert spawned == inline
    assert spawned["ok"] is (change == "none")
