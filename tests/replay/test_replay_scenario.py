"""The checked-in scenario must keep producing the decisions it recorded."""

from __future__ import annotations

from pathlib import Path

import pytest

import replay.rerun_core as rerun_core
from replay.rerun_core import replay_logs
from supervisor.recording import schemas
from tests.replay.conftest import SCENARIO
from tests.replay.tamper import rewrite, topic_index


def test_scenario_replays_exactly() -> None:
    result = replay_logs([SCENARIO])
    assert not result.errors
    assert result.decisions == 1500  # 3 drones x 10 s x 50 Hz
    assert result.n_diff == 0, result.diffs[:3]
    assert all(r.complete for r in result.reports)


def test_replay_reports_a_changed_decision(tmp_path: Path) -> None:
    target = topic_index(SCENARIO, "/drone/d01/decision", 200)

    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        m = schemas.DecisionMsg.FromString(data)
        m.cap_mps += 0.25
        return m.SerializeToString()

    bad = tmp_path / "changed.mcap"
    rewrite(SCENARIO, bad, edit)
    result = replay_logs([bad])
    assert result.n_diff == 1
    (diff,) = result.diffs
    assert diff.drone_id == "d01" and set(diff.fields) == {"cap_mps"}


@pytest.mark.parametrize("nth", [3, 200, 1490 // 3])
def test_stacked_replay_reports_what_one_batch_at_a_time_does(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, nth: int
) -> None:
    """`fleetsafe replay` re-decides 50 batches per call; the same diffs, reasons included."""
    target = topic_index(SCENARIO, "/drone/d02/decision", nth)

    def edit(i: int, topic: str, data: bytes) -> bytes | None:
        if i != target:
            return data
        m = schemas.DecisionMsg.FromString(data)
        m.reason += " (edited)"  # only the reason: compared by replay, not by the tuple check
        return m.SerializeToString()

    bad = tmp_path / "reason.mcap"
    rewrite(SCENARIO, bad, edit)
    stacked = replay_logs([bad])
    monkeypatch.setattr(rerun_core, "STACK_BATCHES", 1)
    alone = replay_logs([bad])
    assert stacked.n_diff == alone.n_diff == 1 and stacked.diffs == alone.diffs
    assert set(stacked.diffs[0].fields) == {"reason"}
