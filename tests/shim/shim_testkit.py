"""Shared helpers for the shim tests: message fields, free ports, worker processes, recorders."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

WALL0_NS = 1_800_000_000_000_000_000
KEY = bytes.fromhex("6b" * 32)


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def command_fields(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "drone_id": "d1",
        "supervisor_id": "s1",
        "seq": 1,
        "stamp_ns": WALL0_NS,
        "cmd_stamp_ns": WALL0_NS - 1_000_000,
        "velocity_mps": [1.0, 0.0, 0.0],
        "yaw_rate_rps": 0.0,
        "cap_mps": 2.0,
        "binding": "force",
        "reason": "test",
    }
    base.update(overrides)
    return base


def caps_fields(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "drone_id": "d1",
        "supervisor_id": "s1",
        "seq": 1,
        "stamp_ns": WALL0_NS,
        "cap_mps": 1.0,
        "binding": "force",
        "reason": "test",
    }
    base.update(overrides)
    return base


REPO = Path(__file__).resolve().parents[2]
FAKE_SUPERVISOR = Path(__file__).with_name("fake_supervisor.py")


def hub_config(port: int) -> zenoh.Config:
    """The test process's zenoh peer: listens on loopback, no multicast scouting."""
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return conf


def spawn(args: list[str], log_path: Path) -> subprocess.Popen[str]:
    """A worker process (never a fork of this one), stderr to `log_path`, stdout piped."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    with log_path.open("w") as log:  # the child keeps its own descriptor
        cmd = [sys.executable, *args]
        out = subprocess.PIPE
        return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=out, stderr=log, text=True)


def shim_args(drone_id: str, key_file: Path, port: int, *extra: str) -> list[str]:
    return [
        "-m",
        "supervisor.cli",
        "shim",
        "--drone-id",
        drone_id,
        "--key-file",
        str(key_file),
        "--connect",
        f"tcp/127.0.0.1:{port}",
        "--no-multicast-scouting",
        *extra,
    ]


def supervisor_args(port: int, drones: dict[str, Path], *extra: str) -> list[str]:
    specs = [a for d, k in drones.items() for a in ("--drone", f"{d}={k}")]
    return [str(FAKE_SUPERVISOR), "--connect", f"tcp/127.0.0.1:{port}", *specs, *extra]


def stop(proc: subprocess.Popen[str], timeout_s: float = 5.0) -> str:
    """SIGTERM, wait, and return stdout (the shim prints its final status JSON there)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def wait_for(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.005) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()


class Recorder:
    """Thread-safe (monotonic receive time, decoded JSON) per key, for zenoh callbacks; and the
    wall clock at each receipt (`wall_ns`), to hold against a payload's own wall stamp."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.samples: dict[str, list[tuple[int, dict[str, Any]]]] = {}
        self.walls: dict[int, int] = {}  # monotonic receive ns -> wall receive ns

    def __call__(self, sample: zenoh.Sample) -> None:
        t, wall = time.monotonic_ns(), time.time_ns()
        item = (t, json.loads(sample.payload.to_bytes()))
        with self.lock:
            self.samples.setdefault(str(sample.key_expr), []).append(item)
            self.walls[t] = wall

    def wall_ns(self, received_ns: int) -> int:
        """The wall clock when the sample received at `received_ns` (monotonic) arrived."""
        with self.lock:
            return self.walls[received_ns]

    def get(self, key: str) -> list[tuple[int, dict[str, Any]]]:
        with self.lock:
            return list(self.samples.get(key, []))


def reap(proc: subprocess.Popen[str]) -> None:
    """kill -9 (if still running), wait and close its pipe."""
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=5.0)
