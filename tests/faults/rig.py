"""The fault-injection rig: a fleet config with keys, a router, supervisor shards, and the
drones' side in this test process.

The drones' side publishes every drone's pose and velocity command at 50 Hz (and the camera's
heartbeat at 10 Hz) and runs, per drone, the shim's own `Watchdog` (real key, real MAC, TTL and
replay checks) on every limited command that arrives. So "commanded" means exactly what it means
on a drone: a command the shim accepted, received within its TTL.
"""

from __future__ import annotations

import bisect
import itertools
import json
import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from supervisor.shim import envelope as env
from supervisor.shim.keys import write_key_file
from supervisor.shim.watchdog import Watchdog, WatchdogConfig
from supervisor.wire import keys
from tests.deploy.loopback import Proc

TTL_NS = 250_000_000
RATE_HZ = 50.0


def write_fleet(
    tmp: Path,
    drones: Sequence[str],
    source_timeout_s: float = 0.5,
    ros: Sequence[tuple[str, str]] = (),
    mode: str = "client",
) -> Path:
    """A fleet config with a key file per JSON drone (and keyless ROS 2 drones `(id, ns)`),
    zenoh as a client of the router given on the command line (`mode="peer"`: listening on the
    endpoint given there instead); returns its path."""
    lines = [
        'supervisor_id = "sup-x"',
        "",
        "[zenoh]",
        f'mode = "{mode}"',
        "listen = []",
        "",
        "[[sources]]",
        'id = "cam-1"',
        f"timeout_s = {source_timeout_s}",
        "",
    ]
    for d, ns in ros:
        lines += ["[[drones]]", f'id = "{d}"', 'codec = "ros2"', f'ros_namespace = "{ns}"', ""]
    (tmp / "keys").mkdir(exist_ok=True)
    for d in drones:
        key_file = tmp / "keys" / f"{d}.key"
        if not key_file.exists():
            write_key_file(key_file, os.urandom(32))
        lines += ["[[drones]]", f'id = "{d}"', f'key_file = "{key_file}"', ""]
    path = tmp / "fleet.toml"
    path.write_text("\n".join(lines))
    return path


def status(session: zenoh.Session, sid: str = "sup-x") -> dict[str, Any]:
    """The supervisor's status, queried over `session`."""
    for reply in session.get(keys.status(sid), timeout=5.0):
        return dict(json.loads(reply.ok.payload.to_bytes()))
    raise AssertionError(f"no status reply from {sid}")


def drone_key(tmp: Path, drone: str) -> bytes:
    return bytes.fromhex((tmp / "keys" / f"{drone}.key").read_text().strip())


def start_shard(tmp: Path, fleet: Path, sid: str, endpoint: str, *extra: str) -> Proc:
    args = [
        "-m",
        "supervisor.cli",
        "shard",
        "--config",
        str(fleet),
        "--supervisor-id",
        sid,
        "--connect",
        endpoint,
        *extra,
    ]
    return Proc(args, tmp / f"{sid}.log")


@dataclass
class DroneLog:
    """What one drone's shim saw: accepted commands (monotonic receive ns, supervisor id)."""

    watchdog: Watchdog
    accepted: list[tuple[int, str]] = field(default_factory=list)
    accepted_commands: list[env.LimitedCommand] = field(default_factory=list)
    raw: list[bytes] = field(default_factory=list)  # every payload received, in order
    refused: int = 0
    caps: list[tuple[int, dict[str, object]]] = field(default_factory=list)


class DroneSide:
    def __init__(
        self,
        session: zenoh.Session,
        tmp: Path,
        drones: Sequence[str],
        velocity_mps: tuple[float, float, float] = (1.0, 0.0, 0.0),
        detector: bool = True,
        also_listen: Sequence[zenoh.Session] = (),
    ) -> None:
        """`also_listen`: more sessions whose limited commands reach the same shims (a drone
        reachable on a second network path)."""
        self.session = session
        self.drones = list(drones)
        self.velocity_mps = velocity_mps
        self.detector = detector
        cfg = WatchdogConfig(ttl_ns=TTL_NS)
        self.logs = {d: DroneLog(Watchdog(d, drone_key(tmp, d), cfg)) for d in drones}
        self.lock = threading.Lock()
        self.sent_ns: dict[int, int] = {}  # command stamp -> monotonic send time
        self.published = 0  # poses, commands and detector frames put so far
        self.cycles_ns: list[int] = []  # monotonic start of every publishing cycle
        self.latency_ns: dict[str, list[tuple[int, int]]] = {d: [] for d in drones}
        self._stop = threading.Event()
        # one subscription per drone and key (an ACL grants a drone its own keys, no wildcards)
        self._subs = [
            sub
            for d in drones
            for sub in (
                session.declare_subscriber(keys.cmd_vel_limited(d), self._on_limited),
                session.declare_subscriber(keys.caps(d), self._on_caps),
            )
        ]
        self._subs += [
            extra.declare_subscriber(keys.cmd_vel_limited(d), self._on_limited)
            for extra in also_listen
            for d in drones
        ]
        self._pubs = {
            d: (session.declare_publisher(keys.pose(d)), session.declare_publisher(keys.cmd_vel(d)))
            for d in drones
        }
        self._det = session.declare_publisher(keys.detections("cam-1"))
        self._thread = threading.Thread(target=self._publish, daemon=True)

    def start(self) -> DroneSide:
        self._thread.start()
        return self

    def _on_limited(self, sample: zenoh.Sample) -> None:
        t = time.monotonic_ns()
        drone = keys.drone_id_of(str(sample.key_expr))
        log = self.logs.get(drone or "")
        if log is None:
            return
        payload = sample.payload.to_bytes()
        with self.lock:
            log.raw.append(payload)
            result = log.watchdog.on_command(payload, t, time.time_ns())
            if isinstance(result, env.Refusal):
                log.refused += 1
                return
            log.accepted.append((t, result.supervisor_id))
            log.accepted_commands.append(result)
            sent = self.sent_ns.get(result.cmd_stamp_ns)
            if sent is not None:
                self.latency_ns[log.watchdog.drone_id].append((t, t - sent))

    def _on_caps(self, sample: zenoh.Sample) -> None:
        drone = keys.drone_id_of(str(sample.key_expr))
        if drone in self.logs:
            body = json.loads(sample.payload.to_bytes())
            with self.lock:
                self.logs[drone].caps.append((time.monotonic_ns(), body))

    def _publish(self) -> None:
        period_ns = round(1e9 / RATE_HZ)
        next_ns = time.monotonic_ns()
        n = 0
        while not self._stop.is_set():
            stamp = time.time_ns()
            with self.lock:
                self.cycles_ns.append(time.monotonic_ns())
            for d in self.drones:
                pose, cmd = self._pubs[d]
                pose.put(
                    json.dumps(
                        {
                            "stamp_ns": stamp,
                            "position_m": [0.0, 0.0, 1.5],
                            "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
                            "velocity_mps": [0.0, 0.0, 0.0],
                        }
                    )
                )
                with self.lock:
                    self.sent_ns[stamp] = time.monotonic_ns()
                cmd.put(json.dumps({"stamp_ns": stamp, "velocity_mps": list(self.velocity_mps)}))
                with self.lock:
                    self.published += 2
                stamp += 1  # a distinct stamp per drone, to match latencies
            if self.detector and n % 5 == 0:
                self._det.put(json.dumps({"stamp_ns": time.time_ns(), "persons": []}))
                with self.lock:
                    self.published += 1
            n += 1
            next_ns += period_ns
            self._stop.wait(max(0.0, (next_ns - time.monotonic_ns()) / 1e9))

    def owners_since(self, t_ns: int) -> dict[str, set[str]]:
        with self.lock:
            return {d: {s for t, s in log.accepted if t >= t_ns} for d, log in self.logs.items()}

    def accepted(self, drone: str) -> list[tuple[int, str]]:
        with self.lock:
            return list(self.logs[drone].accepted)

    def max_gap_ns(self, drone: str, start_ns: int, end_ns: int) -> int:
        """Longest time without an accepted command within [start, end]."""
        return self.worst_gap(drone, start_ns, end_ns)[1]

    def worst_gap(self, drone: str, start_ns: int, end_ns: int) -> tuple[int, int]:
        """(start of the longest time without an accepted command in [start, end], its length)."""
        times = [start_ns] + [t for t, _ in self.accepted(drone) if start_ns <= t <= end_ns]
        gaps = np.diff([*times, end_ns])
        i = int(np.argmax(gaps))
        return times[i], int(gaps[i])

    def uncommanded_ns(self, drone: str, start_ns: int, end_ns: int) -> int:
        """Longest wait, within [start, end], from a command sent (after the last accepted one)
        to the next accepted limited command: the time the system left the drone uncommanded.
        Unlike `max_gap_ns` it does not count stalls of this test's own publisher."""
        times = [t for t, _ in self.accepted(drone) if start_ns <= t <= end_ns] + [end_ns]
        with self.lock:
            cycles = list(self.cycles_ns)
        worst = 0
        for a, b in itertools.pairwise(times):
            i = bisect.bisect_right(cycles, a)
            if i < len(cycles) and cycles[i] < b:
                worst = max(worst, b - cycles[i])
        return worst

    def latencies_ms(self, drones: Sequence[str], start_ns: int, end_ns: int) -> np.ndarray:
        with self.lock:
            lat = [v for d in drones for t, v in self.latency_ns[d] if start_ns <= t <= end_ns]
        return np.asarray(lat, dtype=float) / 1e6

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for s in self._subs:
            s.undeclare()
        for pose, cmd in self._pubs.values():
            pose.undeclare()
            cmd.undeclare()
        self._det.undeclare()
