"""rerun: `fleetsafe view` writes a recording; rerun's own MCAP loader reads our logs; the live
sink streams the same view. Only the rerun CLI's file commands run (no viewer, offline)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import rerun as rr

from replay.rerun_sink import RerunSink
from replay.scenario import ScenarioSpec, SyntheticFleet, record_scenario
from replay.view import view
from supervisor.core.clock import ManualClock
from tests.replay.conftest import SCENARIO, START_NS

RERUN = shutil.which("rerun")


def _entities(rrd: Path) -> dict[str, int]:
    """entity path -> rows, from `rerun rrd print`."""
    out = subprocess.run(
        [RERUN or "rerun", "rrd", "print", str(rrd)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    rows: dict[str, int] = {}
    for line in out.splitlines():
        if " rows " in line and " - /" in line:
            n = int(line.split(" with ")[1].split(" rows")[0])
            path = line.split(" - ")[1].split(" ")[0]
            rows[path] = rows.get(path, 0) + n
    return rows


@pytest.mark.skipif(RERUN is None, reason="the rerun CLI is not installed")
def test_view_writes_a_recording_with_the_fleet(small_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "view.rrd"
    rec = rr.RecordingStream("fleetsafe-test")
    rec.save(str(out))
    counts = view([small_log], rec)
    rec.flush()
    rec.disconnect()
    assert counts == {"poses": 300, "detections": 30, "decisions": 300}
    rows = _entities(out)
    for d in ("d00", "d01"):
        assert rows.get(f"/world/drones/{d}", 0) >= 150
        for series in ("speed_mps", "cap_mps", "distance_m"):
            assert rows.get(f"/plots/{d}/{series}", 0) >= 100, (d, series, rows)
        assert rows.get(f"/world/trails/{d}", 0) >= 10
    assert rows.get("/world/persons/cam", 0) == 30
    assert rows.get("/world/collaborative_radius/cam", 0) == 30


def _rerun_mcap_rows(log: Path, out: Path, entity: str, message: str) -> tuple[int, str]:
    """`rerun mcap convert LOG` then `rerun rrd print`: the rows of `message` columns on
    `entity`, and the whole printout."""
    subprocess.run(
        [RERUN or "rerun", "mcap", "convert", str(log), "-o", str(out)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    text = subprocess.run(
        [RERUN or "rerun", "rrd", "print", str(out)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    lines = [ln for ln in text.splitlines() if entity in ln and message in ln]
    return sum(int(ln.split(" with ")[1].split(" rows")[0]) for ln in lines), text


@pytest.mark.skipif(RERUN is None, reason="the rerun CLI is not installed")
def test_rerun_mcap_loader_decodes_our_protobuf_channels(tmp_path: Path) -> None:
    """An independent reader: rerun's built-in MCAP loader, offline, no fleetsafe code."""
    out = tmp_path / "scenario.rrd"
    n, text = _rerun_mcap_rows(
        SCENARIO, out, "/drone/d00/decision", "fleetsafe.log.Decision:message"
    )
    assert n == 500
    assert "fleetsafe.log.Pose:message" in text and "fleetsafe.log.Detections:message" in text


@pytest.mark.skipif(RERUN is None, reason="the rerun CLI is not installed")
def test_rerun_mcap_loader_decodes_a_per_batch_log(tmp_path: Path) -> None:
    """The service's per-batch decision records, through rerun's own MCAP loader."""
    log = record_scenario(
        tmp_path / "log", ScenarioSpec(n_drones=2), 3.0, START_NS, decision_records="per_batch"
    )
    out = tmp_path / "batch.rrd"
    n, _ = _rerun_mcap_rows(log, out, "/fleetsafe/decisions", "fleetsafe.log.Decisions:message")
    assert n == 150


def test_view_of_a_per_batch_log_shows_every_decision(tmp_path: Path) -> None:
    log = record_scenario(
        tmp_path / "log", ScenarioSpec(n_drones=2), 3.0, START_NS, decision_records="per_batch"
    )
    rec = rr.RecordingStream("fleetsafe-test-batch")
    rec.save(str(tmp_path / "view.rrd"))
    counts = view([log], rec)
    rec.flush()
    rec.disconnect()
    assert counts == {"poses": 300, "detections": 30, "decisions": 300}


def test_live_rerun_sink_streams_the_view(tmp_path: Path) -> None:
    out = tmp_path / "live.rrd"
    rec = rr.RecordingStream("fleetsafe-live")
    rec.save(str(out))
    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    sink = RerunSink(fleet.model, rec=rec)
    clock = ManualClock(START_NS)
    for k in range(50):
        clock.set(START_NS + k * 20_000_000)
        fleet.step(sink, clock.now_ns())
    sink.close()
    rec.disconnect()
    assert sink.dropped == 0
    if RERUN is not None:
        rows = _entities(out)
        assert rows.get("/plots/d01/cap_mps", 0) == 50
        assert rows.get("/world/drones/d00", 0) == 50
    else:
        assert out.stat().st_size > 10_000
