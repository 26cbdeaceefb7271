"""The checked-in scenario must keep producing the decisions it recorded."""

from __future__ import annotations

from pathlib import Path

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
