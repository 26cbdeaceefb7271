"""`open_sink(config)`, as `fleetsafe run --record DIR` calls it, records an auditable log."""

from __future__ import annotations

from pathlib import Path

import pytest

from replay.audit.run import audit_logs
from supervisor import recording
from supervisor.core.clock import ManualClock
from supervisor.core.engine import decide
from supervisor.core.inputs import Pose, VelocityCommand
from supervisor.service import config as config_mod
from supervisor.service import setup


def test_open_sink_from_fleet_config(tmp_path: Path) -> None:
    base = config_mod.load_config(None)
    cfg = base.model_copy(
        update={"recording": base.recording.model_copy(update={"directory": tmp_path})}
    )
    loaded = setup.load_model(cfg)
    clock = ManualClock(1_765_700_000_000_000_000)
    sink = recording.open_sink(cfg, loaded, clock)
    fleet = setup.new_fleet(cfg, loaded)
    det = setup.new_detections(cfg)
    for _ in range(20):
        now = clock.now_ns()
        for d in fleet.ids:
            pose = Pose(d, now, (1.0, 2.0, 1.0), (1.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0))
            fleet.apply_pose(pose, now)
            sink.on_input("pose", f"fleetsafe/drone/{d}/pose", now, pose)
            cmd = VelocityCommand(d, now, (3.0, 0.0, 0.0))
            fleet.apply_command(cmd, now)
            sink.on_input("cmd_vel", f"fleetsafe/drone/{d}/cmd_vel", now, cmd)
        batch = decide(loaded.model, fleet, det.snapshot(now), now, loaded.timeouts)
        sink.on_decisions(batch, range(len(fleet)))
        clock.advance(20_000_000)
    sink.close()
    files = list(sink.stats().files)
    result = audit_logs(files)
    rep = result.report
    assert rep["hash_chain"]["ok"]
    assert rep["command_compliance"]["decisions"] == 20 * len(cfg.drones)
    assert rep["command_compliance"]["recomputed_different"] == 0
    names = {a["name"] for a in rep["session"]["artifacts"]}
    assert f"policy/{cfg.policy}.toml" in names
    for name, sha in loaded.hashes.items():  # the service's own content hashes
        kind, _, ident = name.partition(":")
        logged = {
            a["name"].split("/")[0] + ":" + a["name"].split("/")[1][:-5]: a["sha256"]
            for a in rep["session"]["artifacts"]
        }
        key = f"{kind}:{ident}" if ident else "body_regions:body_regions"
        assert logged[key] == sha


def test_recording_section_maps_onto_recorder_config(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from pydantic import BaseModel, ValidationError

    from supervisor.recording.service_hook import recorder_config

    class Section(BaseModel):  # what the fleet config's [recording] may grow into
        directory: Path | None = None
        flush_interval_s: float | None = None
        bogus: int | None = None

    cfg = recorder_config(
        SimpleNamespace(recording=Section(directory=tmp_path, flush_interval_s=0.25))
    )
    assert cfg.directory == tmp_path and cfg.flush_interval_s == 0.25
    assert cfg.chunk_size_bytes == 64 * 1024
    with pytest.raises(ValidationError):
        recorder_config(SimpleNamespace(recording=Section(directory=tmp_path, bogus=1)))
