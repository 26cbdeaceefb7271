"""The checked-in scenario is what today's core decides: recorded anew (tests/data/
make_scenario.py's spec, in a temporary directory), every decision row is the logged one.

The log-based tests audit the checked-in file with the timeouts and profiles it logged, so they
cannot see a change of the core's defaults (say, a command timeout ten times longer: no
`command_stale` episode at 8.18 s); this test does.
"""

from __future__ import annotations

from pathlib import Path

from replay.reader import LogReader
from replay.scenario import ScenarioSpec, record_scenario
from supervisor.recording import schemas
from tests.data.make_scenario import DURATION_S, START_NS
from tests.replay.conftest import SCENARIO


def _decisions(path: Path) -> list[tuple[object, ...]]:
    with open(path, "rb") as f:
        rows = []
        for m in LogReader(f).messages():
            if m.topic.endswith("/decision"):
                d = schemas.DecisionMsg.FromString(m.data)
                v = d.limited_velocity_mps
                rows.append((d.stamp_ns, d.drone_id, d.binding, d.reason, d.cap_mps, v.x, v.y, v.z))
    return rows


def test_the_checked_in_scenario_is_what_the_core_decides_today(tmp_path: Path) -> None:
    fresh = record_scenario(tmp_path, ScenarioSpec(n_drones=3), DURATION_S, START_NS)
    want, got = _decisions(SCENARIO), _decisions(fresh)
    assert len(got) == len(want) == 1500
    diff = [(a, b) for a, b in zip(want, got, strict=True) if a != b]
    assert not diff, f"{len(diff)} decisions differ; first: {diff[0]}"
    stale = [r for r in got if r[2] == "command_stale"]
    assert len(stale) == 16 and stale[0][1] == "d01" and stale[0][0] - START_NS == 8_180_000_000
