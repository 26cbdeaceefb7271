"""With more drones than the report plots, it plots those with findings first, and the verdict
counts every drone's findings by name."""

from __future__ import annotations

import re
from pathlib import Path

from replay.audit.html import MAX_DRONE_PLOTS, render
from replay.audit.run import audit_logs
from replay.audit.text import summary
from replay.scenario import ScenarioSpec, record_scenario
from supervisor.recording import schemas
from tests.replay.tamper import rewrite, topic_index


def test_the_drone_with_an_over_cap_output_is_plotted_first(tmp_path: Path) -> None:
    n = MAX_DRONE_PLOTS + 4
    src = record_scenario(tmp_path, ScenarioSpec(n_drones=n), 3.0, 1_765_500_000_000_000_000)
    last = f"d{n - 1:02d}"
    target = topic_index(src, f"/drone/{last}/decision", 40)

    def over_cap(i: int, _topic: str, data: bytes) -> bytes:
        if i != target:
            return data
        m = schemas.DecisionMsg.FromString(data)
        m.limited_velocity_mps.x = m.cap_mps + 1.0
        return m.SerializeToString()

    log = tmp_path / "edited.mcap"
    rewrite(src, log, over_cap)
    res = audit_logs([log])
    by = res.report["command_compliance"]["by_drone"]
    assert by == {last: {"violations": 1, "recomputed_different": 1}}
    assert f"{last}: 1 over cap, 1 not reproduced" in summary(res.report)
    page = render(res)
    plotted = re.findall(r"drone (d\d\d)", page)
    assert plotted[0] == last  # the first speed plot
    assert len(set(plotted)) == MAX_DRONE_PLOTS and "those with the most findings first" in page
