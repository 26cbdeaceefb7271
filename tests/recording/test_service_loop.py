"""The real decision loop (supervisor.service.Supervisor on the in-memory transport, manual
clock) with the recorder attached: every published row is logged, and the log replays."""

from __future__ import annotations

import json
from pathlib import Path

from replay.audit.run import audit_logs
from replay.rerun_core import replay_logs
from supervisor import recording
from supervisor.core.clock import ManualClock
from supervisor.service import config as config_mod
from supervisor.service import supervisor as svc
from supervisor.service import transport

T0 = 1_800_000_000_000_000_000
MS = 1_000_000


def test_service_loop_log_audits_and_replays(tmp_path: Path) -> None:
    cfg = config_mod.parse_config(
        {
            "drones": [{"id": f"d{i}"} for i in range(4)],
            "sources": [{"id": "cam"}],
            "recording": {"directory": str(tmp_path), "flush_interval_s": 10.0},
        }
    )
    clock = ManualClock(T0)
    sink = recording.open_sink(cfg, None, clock)
    bus = transport.Bus()
    sup = svc.Supervisor(cfg, transport.InMemoryTransport(bus), clock, sink)
    sup.connect()
    client = transport.InMemoryTransport(bus)
    published = 0
    for k in range(100):
        now = clock.now_ns()
        for i in range(4):
            if (k + i) % 3 == 0:
                continue  # not every drone speaks every step: sub-batches in arrival order
            d = f"d{(i * 3 + k) % 4}"
            body = {
                "stamp_ns": now,
                "position_m": [2.0 * i, 1.0, 1.2],
                "orientation_wxyz": [1, 0, 0, 0],
                "velocity_mps": [0.5, 0, 0],
            }
            client.publisher(f"fleetsafe/drone/{d}/pose")(json.dumps(body).encode())
            cmd = {"stamp_ns": now, "velocity_mps": [3.0, 0.5 * i, 0.0]}
            client.publisher(f"fleetsafe/drone/{d}/cmd_vel")(json.dumps(cmd).encode())
        if k % 5 == 0:
            frame = {"stamp_ns": now, "persons": [{"id": "p0", "position_m": [3.0, 2.0, 0.0]}]}
            client.publisher("fleetsafe/detections/cam")(json.dumps(frame).encode())
        if k == 40:
            client.publisher("fleetsafe/drone/d1/cmd_vel")(b'{"stamp_ns": 1, "velocity_mps": 3}')
        published += len(sup.step(tick=k % 4 == 0))
        clock.advance(10 * MS)
    sup.stop()
    files = list(sink.stats().files)
    rep = audit_logs(files).report
    cmd = rep["command_compliance"]
    assert rep["hash_chain"]["ok"], rep["hash_chain"]
    assert cmd["decisions"] == published > 200
    assert cmd["violations"] == 0 and cmd["recomputed_different"] == 0, cmd["mismatch_examples"]
    result = replay_logs(files)
    assert result.decisions == published and result.n_diff == 0, result.diffs[:2]
