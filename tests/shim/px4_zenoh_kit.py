"""Helpers for the px4-zenoh tests: routers, the PX4 stand-in's events, raw-sample recorders."""

from __future__ import annotations

import itertools
import json
import math
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from supervisor.wire import rmw_zenoh as rmw
from tests.shim.shim_testkit import spawn, wait_for

HERE = Path(__file__).parent
STANDIN = HERE / "px4_standin.py"
ROUTER = HERE / "zenoh_router.py"
SETPOINT = struct.Struct("<Q3f3f3f3fff")  # the note's TrajectorySetpoint, decoded here by hand
MODE = struct.Struct("<Q7?")


def free_ports(n: int) -> list[int]:
    """`n` distinct free loopback ports (each held until all are chosen, so none repeats)."""
    sockets = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in sockets]
    finally:
        for s in sockets:
            s.close()


def router_config(port: int) -> zenoh.Config:
    """A zenoh router on loopback (the vehicle's own router on the companion)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return conf


def client_config(port: int) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return conf


class Proc:
    """A child process whose stdout is JSON lines (or `ready`), read by a thread."""

    def __init__(self, args: list[str], log_path: Path) -> None:
        self.proc = spawn(args, log_path)
        self.lock = threading.Lock()
        self.lines: list[dict[str, Any]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            text = line.strip()
            item = {"event": "ready"} if text == "ready" else None
            if item is None:
                try:
                    item = json.loads(text)
                except ValueError:
                    item = {"event": "text", "text": text}
            with self.lock:
                self.lines.append(item)

    def events(self, name: str | None = None) -> list[dict[str, Any]]:
        with self.lock:
            return [e for e in self.lines if name is None or e.get("event") == name]

    def wait(self, name: str, timeout_s: float, n: int = 1) -> dict[str, Any]:
        if not wait_for(lambda: len(self.events(name)) >= n, timeout_s):
            raise AssertionError(f"no {name!r} event within {timeout_s} s: {self.events()[-5:]}")
        return self.events(name)[n - 1]

    def terminate(self, timeout_s: float = 20.0) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=20.0)  # the pipe is at its end once the process is gone
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def status(self) -> dict[str, Any]:
        """The shim's final status (the last JSON object it printed)."""
        objects = [e for e in self.events() if "autopilot" in e]
        return objects[-1] if objects else {}


def standin_args(vehicle_port: int, *extra: str) -> list[str]:
    return [str(STANDIN), "--connect", f"tcp/127.0.0.1:{vehicle_port}", *extra]


def px4_zenoh_args(vehicle_port: int, *extra: str) -> list[str]:
    return ["--autopilot", "px4-zenoh", "--vehicle-connect", f"tcp/127.0.0.1:{vehicle_port}",
            *extra]  # fmt: skip


class RawRecorder:
    """(monotonic receive ns, wall receive ns, key, payload bytes) per sample, thread-safe; and
    each sample's attachment (rmw_zenoh's carries the publisher's wall clock at the put)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.samples: list[tuple[int, int, str, bytes]] = []
        self.attachments: dict[int, bytes] = {}  # by receive monotonic ns

    def __call__(self, sample: zenoh.Sample) -> None:
        item = (time.monotonic_ns(), time.time_ns(), str(sample.key_expr),
                sample.payload.to_bytes())  # fmt: skip
        attachment = sample.attachment
        with self.lock:
            self.samples.append(item)
            if attachment is not None:
                self.attachments[item[0]] = attachment.to_bytes()

    def source_wall_ns(self, received_ns: int) -> int:
        """The publisher's wall clock at the put of the sample received at `received_ns`
        (monotonic), from its rmw_zenoh attachment."""
        with self.lock:
            return int(rmw.ATTACHMENT.unpack(self.attachments[received_ns])[1])

    def get(self, contains: str = "", after_ns: int = 0) -> list[tuple[int, int, str, bytes]]:
        with self.lock:
            return [s for s in self.samples if contains in s[2] and s[0] >= after_ns]

    def times(self, contains: str, after_ns: int = 0) -> list[int]:
        return [s[0] for s in self.get(contains, after_ns)]


def setpoint_velocity(payload: bytes) -> tuple[tuple[float, float, float], float, bool]:
    """(NED velocity, yawspeed, position all NaN) of a TrajectorySetpoint sample."""
    v = SETPOINT.unpack_from(payload, 4)
    return (v[4], v[5], v[6]), v[14], all(math.isnan(x) for x in v[1:4])


def max_gap_s(times_ns: list[int]) -> float:
    return max((b - a for a, b in itertools.pairwise(times_ns)), default=0) / 1e9
