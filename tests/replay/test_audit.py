"""The audit: verdicts, exit codes, the over-cap command, truncated logs."""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from replay.audit.run import audit_logs
from replay.reader import LogReader
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.cli import main
from supervisor.core.clock import ManualClock
from supervisor.core.decision import DecisionBatch
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder
from tests.replay.conftest import SCENARIO, START_NS


class _OverCap:
    """Passes everything through, but once sends drone 1 at 1.2x its cap."""

    def __init__(self, inner: Recorder, at_batch: int) -> None:
        self.inner, self.at, self.n = inner, at_batch, 0

    def on_input(self, kind, key, recv_ns, value) -> None:  # type: ignore[no-untyped-def]
        self.inner.on_input(kind, key, recv_ns, value)

    def on_decisions(
        self, batch: DecisionBatch, rows: Sequence[int], reasons: Sequence[str] | None = None
    ) -> None:
        self.n += 1
        if self.n == self.at:
            lim = batch.limited_velocity_mps.copy()
            lim[1] = [1.2 * batch.cap_mps[1] + 0.1, 0.0, 0.0]
            batch = dataclasses.replace(batch, limited_velocity_mps=lim)
        self.inner.on_decisions(batch, rows)

    def close(self) -> None:
        self.inner.close()


def test_injected_over_cap_command_fails_command_compliance(tmp_path: Path) -> None:
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    rec = Recorder(RecorderConfig(directory=tmp_path), fleet.session_info(), clock=clock)
    sink = _OverCap(rec, at_batch=40)
    for k in range(80):
        clock.set(START_NS + k * 20_000_000)
        fleet.step(sink, clock.now_ns())
    sink.close()
    (log,) = rec.stats().files
    out = tmp_path / "verdict.json"
    rc = main(["audit", str(log), "--json", str(out), "--quiet"])
    assert rc == 1
    rep = json.loads(out.read_text())
    cmd = rep["command_compliance"]
    assert rep["verdict"] == "FAIL" and rep["hash_chain"]["ok"]
    assert cmd["violations"] == 1 and cmd["decisions"] == 160
    assert cmd["percent"] < 100.0
    (ex,) = cmd["examples"]
    assert ex["drone_id"] == "d01" and ex["output_mps"] > ex["cap_mps"]
    assert cmd["recomputed_different"] == 1  # the logged output does not follow from inputs


def test_scenario_passes_command_compliance_and_exit_zero(tmp_path: Path, capsys) -> None:
    out = tmp_path / "v.json"
    assert main(["audit", str(SCENARIO), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "command compliance: 1500/1500" in text and "hash chain: VERIFIED" in text
    rep = json.loads(out.read_text())
    assert rep["verdict"] == "WARN"  # the scenario's injected faults leave two gaps
    assert rep["command_compliance"]["percent"] == 100.0
    assert rep["stale_inputs"]["all_handled"] and rep["stale_inputs"]["count"] == 6
    kinds = {e["kind"] for e in rep["stale_inputs"]["episodes"]}
    assert kinds == {"pose_stale", "command_invalid", "source_stale:cam", "command_stale"}
    # d01's planner goes quiet at 8.0 s (last command 7.98 s): stale after the 0.2 s command
    # timeout, answered with zero until commands resume at 8.5 s
    (quiet,) = [e for e in rep["stale_inputs"]["episodes"] if e["kind"] == "command_stale"]
    assert quiet["drone_id"] == "d01" and quiet["handled_conservatively"]
    assert quiet["start_ns"] - 1_765_500_000_000_000_000 == 8_180_000_000
    assert quiet["decisions"] == 16
    assert rep["exposure"]["policy_zone_s"]["d00/main-aisle"] > 9.0
    for r in rep["exposure"]["contact_force_by_region"].values():
        assert r["within_limit"] and r["output_force_n"] <= r["limit_n"] * (1 + 1e-9)


def test_chain_process_flag_gives_the_same_verdict(tmp_path: Path) -> None:
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    assert main(["audit", str(SCENARIO), "--quiet", "--json", str(one)]) == 0
    assert main(["audit", str(SCENARIO), "--quiet", "--chain-process", "--json", str(two)]) == 0
    assert json.loads(one.read_text()) == json.loads(two.read_text())


def test_truncated_log_recovers_every_complete_chunk() -> None:
    data = SCENARIO.read_bytes()
    whole = LogReader(io.BytesIO(data))
    total = sum(1 for _ in whole.messages())
    counts = []
    for cut in np.linspace(200, len(data) - 1, 9).astype(int):
        r = LogReader(io.BytesIO(data[:cut]))
        n = sum(1 for _ in r.messages())
        assert not r.report.complete and r.report.error
        assert r.report.parsed_bytes <= cut and r.report.messages == n
        counts.append(n)
    assert counts == sorted(counts) and counts[-1] == total and counts[0] == 0


def test_audit_of_a_truncated_log_reports_what_was_recovered(tmp_path: Path) -> None:
    data = SCENARIO.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    result = audit_logs([cut])
    (f,) = result.report["files"]
    assert not f["complete"] and 0 < f["recovered_bytes"] < f["size_bytes"]
    assert result.report["hash_chain"]["ok"]
    assert result.report["command_compliance"]["recomputed_different"] == 0
    assert result.verdict == "WARN"
