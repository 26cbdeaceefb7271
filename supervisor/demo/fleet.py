"""The simulated fleet and the person detector, and the loop that flies them.

`ZenohFleet` talks to the supervisor exactly as real clients do: each drone publishes its pose
and velocity command as JSON on the contract's keys and flies the latest limited command it has
received (hovering when none is fresher than `ttl_s`, as the drone-side shim would); the
detector publishes every person at 10 Hz. `fly` runs the mission either through such a fleet
(governed, real time) or with commands applied directly (ungoverned, as fast as it computes).
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import zenoh

from supervisor.demo.metrics import Evaluator
from supervisor.demo.mission import ForceField
from supervisor.demo.quadrotor import Quadrotors
from supervisor.demo.scenario import People, Scenario
from supervisor.wire import keys

F64 = npt.NDArray[np.float64]
# (t_s, positions, velocities, commands, persons) -> velocities to fly
Actuate = Callable[[float, F64, F64, F64, F64], F64]
Progress = Callable[[float, ForceField, Evaluator], None]


class ZenohFleet:
    def __init__(
        self, session: zenoh.Session, s: Scenario, drone_ids: list[str], source_id: str
    ) -> None:
        self.s = s
        self.ids = drone_ids
        self.ttl_ns = 250_000_000
        self.pose_pubs = [session.declare_publisher(keys.pose(d)) for d in drone_ids]
        self.cmd_pubs = [session.declare_publisher(keys.cmd_vel(d)) for d in drone_ids]
        self.det_pub = session.declare_publisher(keys.detections(source_id))
        self.index = {d: i for i, d in enumerate(drone_ids)}
        self.limited = np.zeros((len(drone_ids), 3))
        self.limited_ns = np.zeros(len(drone_ids), dtype=np.int64)
        self.bindings: Counter[str] = Counter()
        self.received = 0
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(keys.ALL_LIMITED, self._on_limited)
        self.rng = np.random.default_rng(s.seed + 1)
        self.people = People(s)
        self._det_every = max(1, round(s.control_hz / s.detector_hz))
        self._step = 0

    def _on_limited(self, sample: zenoh.Sample) -> None:
        i = self.index.get(keys.drone_id_of(str(sample.key_expr)) or "")
        if i is None:
            return
        msg = json.loads(sample.payload.to_bytes())
        with self._lock:
            self.limited[i] = msg["velocity_mps"]
            self.limited_ns[i] = time.time_ns()
            self.bindings[msg["binding"]] += 1
            self.received += 1

    def detect(self, t_s: float) -> None:
        persons = []
        pos = self.people.positions_m(t_s)
        vel = self.people.velocities_mps(t_s)
        noise = self.rng.normal(0.0, self.s.detector_sigma_m, pos.shape) * [1.0, 1.0, 0.0]
        for pid, p, v in zip(self.people.ids, pos + noise, vel, strict=True):
            persons.append(
                {
                    "id": pid,
                    "position_m": [float(p[0]), float(p[1]), 0.0],
                    "velocity_mps": [float(v[0]), float(v[1]), 0.0],
                    "height_m": self.s.person_height_m,
                    "position_sigma_m": self.s.detector_sigma_m,
                }
            )
        self.det_pub.put(json.dumps({"stamp_ns": time.time_ns(), "persons": persons}))

    def actuate(self, t_s: float, pos: F64, vel: F64, cmd: F64, persons: F64) -> F64:
        if self._step % self._det_every == 0:
            self.detect(t_s)
        self._step += 1
        now = time.time_ns()
        with self._lock:
            fresh = (now - self.limited_ns) < self.ttl_ns
            out = np.where(fresh[:, None], self.limited, 0.0)
        for i in range(len(self.ids)):
            p, v, c = pos[i], vel[i], cmd[i]
            self.pose_pubs[i].put(
                json.dumps(
                    {
                        "stamp_ns": now,
                        "position_m": [float(p[0]), float(p[1]), float(p[2])],
                        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
                        "velocity_mps": [float(v[0]), float(v[1]), float(v[2])],
                    }
                )
            )
            self.cmd_pubs[i].put(
                json.dumps(
                    {"stamp_ns": now, "velocity_mps": [float(c[0]), float(c[1]), float(c[2])]}
                )
            )
        return np.asarray(out)

    def close(self) -> None:
        self.sub.undeclare()
        for p in [*self.pose_pubs, *self.cmd_pubs, self.det_pub]:
            p.undeclare()


def direct(t_s: float, pos: F64, vel: F64, cmd: F64, persons: F64) -> F64:
    """Ungoverned: the drone flies what the mission commands."""
    return cmd


def fly(
    s: Scenario,
    duration_s: float,
    actuate: Actuate,
    evaluator: Evaluator,
    max_decel_mps2: float,
    max_speed_mps: float,
    realtime: bool,
    progress: Progress | None = None,
    progress_every_s: float = 2.0,
) -> ForceField:
    people = People(s)
    drones = Quadrotors(s.start_positions_m(), max_decel_mps2, max_speed_mps)
    mission = ForceField(s, drones.position_m)
    dt = 1.0 / s.control_hz
    steps = round(duration_s * s.control_hz)
    t_wall0 = time.monotonic()
    next_progress = progress_every_s
    for k in range(steps):
        t = k * dt
        persons = people.positions_m(t)
        cmd = mission.command_mps(drones.position_m, persons)
        v_fly = actuate(t, drones.position_m, drones.velocity_mps, cmd, persons)
        if realtime:  # the supervisor answers during this sleep
            delay = t_wall0 + (k + 1) * dt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        evaluator.check_reach(drones.position_m, drones.velocity_mps, v_fly, persons)
        drones.step(v_fly, dt)
        evaluator.observe(t, dt, drones.position_m, drones.velocity_mps, people.positions_m(t + dt))
        if progress is not None and t + dt >= next_progress:
            progress(t + dt, mission, evaluator)
            next_progress += progress_every_s
    return mission
