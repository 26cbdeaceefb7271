"""A client that knows only the documented wire contract (docs/service.md).

Imports nothing from fleetsafe: it writes a fleet config, starts `python -m supervisor.cli run`
as any operator would, and flies one drone with plain zenoh and JSON.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _open(endpoint: str, proc: subprocess.Popen[bytes], timeout_s: float = 20.0) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    deadline = time.monotonic() + timeout_s
    while True:
        assert proc.poll() is None, "the supervisor exited"
        try:
            return zenoh.open(conf)
        except zenoh.ZError:
            assert time.monotonic() < deadline, "the supervisor never listened"
            time.sleep(0.1)


def test_plain_zenoh_json_client_gets_limited_commands(tmp_path: Path) -> None:
    port = _free_port()
    config = tmp_path / "fleet.toml"
    config.write_text(
        f"""
supervisor_id = "plain"
[zenoh]
listen = ["tcp/127.0.0.1:{port}"]
[[sources]]
id = "cam"
[[drones]]
id = "alpha"
airframe = "cognifly-carbon"
"""
    )
    log = (tmp_path / "sup.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "supervisor.cli", "run", "--config", str(config)],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    got: list[dict[str, object]] = []
    lock = threading.Lock()

    def on_limited(sample: zenoh.Sample) -> None:
        with lock:
            got.append(json.loads(sample.payload.to_bytes()))

    try:
        with _open(f"tcp/127.0.0.1:{port}", proc) as s:
            deadline = time.monotonic() + 20.0
            while not [r for r in s.get("fleetsafe/supervisor/plain/status") if r.ok]:
                assert time.monotonic() < deadline, "no status reply"
                time.sleep(0.1)
            sub = s.declare_subscriber("fleetsafe/drone/alpha/cmd_vel_limited", on_limited)
            for _ in range(20):
                now = time.time_ns()
                s.put(
                    "fleetsafe/detections/cam",
                    json.dumps(
                        {"stamp_ns": now, "persons": [{"id": "bob", "position_m": [2.0, 0.0, 0.0]}]}
                    ),
                )
                s.put(
                    "fleetsafe/drone/alpha/pose",
                    json.dumps(
                        {
                            "stamp_ns": now,
                            "position_m": [0.0, 0.0, 1.3],
                            "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
                            "velocity_mps": [0.0, 0.0, 0.0],
                        }
                    ),
                )
                s.put(
                    "fleetsafe/drone/alpha/cmd_vel",
                    json.dumps({"stamp_ns": now, "velocity_mps": [5.0, 0.0, 0.0]}),
                )
                time.sleep(0.02)
            time.sleep(0.2)
            sub.undeclare()
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop
        code = proc.wait(10)
        log.close()
    with lock:
        answers = [m for m in got if m["binding"] not in ("pose_stale", "command_stale")]
    assert len(answers) >= 15, (tmp_path / "sup.log").read_text()
    for m in answers:
        assert m["drone_id"] == "alpha" and m["supervisor_id"] == "plain"
        vx, vy, vz = m["velocity_mps"]  # type: ignore[misc]
        assert 0.0 < vx <= float(m["cap_mps"]) < 5.0  # type: ignore[arg-type]
        assert (vy, vz) == (0.0, 0.0)
        assert isinstance(m["seq"], int) and isinstance(m["reason"], str)
    assert code == 0
