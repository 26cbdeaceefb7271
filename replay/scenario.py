"""A deterministic synthetic fleet: the paper's validation scene, driven through the core.

Drones fly a force field between two attraction points at each end of a hall (policy:
warehouse-altitude, one lane in its slow main aisle), past people who
repel them; a detector reports the people at 10 Hz. The checked-in regression scenario,
the SIGKILL test and the benchmarks all drive the core and a sink with it, in whatever time the
caller gives (a ManualClock for deterministic logs, the system clock for a live recorder).
Optional faults: a pose dropout, a silent detector and a rejected command.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from profiles.loading import (
    load_airframe_with_hash,
    load_body_regions_with_hash,
    load_policy_with_hash,
)
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.clock import ManualClock
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Person, Pose, Rejected, VelocityCommand
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.recording.config import DecisionRecords, InputRecords, RecorderConfig
from supervisor.recording.recorder import Recorder
from supervisor.recording.session import Artifact, SessionInfo
from supervisor.service.sink import DecisionSink

HALL_M = (30.0, 16.0)
END_X_M = (7.5, 29.0)  # clear of the warehouse policy's no-fly packing station
PERSONS_M = ((12.0, 6.0, 0.0), (17.0, 10.0, 0.0), (22.0, 4.0, 0.0))
SEC = 1_000_000_000


@dataclass(frozen=True)
class ScenarioSpec:
    n_drones: int = 3
    rate_hz: float = 50.0
    detection_rate_hz: float = 10.0
    airframe: str = "cognifly-carbon"
    policy: str = "warehouse-altitude"
    seed: int = 7
    # pose dropout at 4 s, detector silent at 6 s, bad command at 2 s, commands stop at 8 s
    faults: bool = True


class SyntheticFleet:
    def __init__(self, spec: ScenarioSpec, start_ns: int) -> None:
        self.spec = spec
        self.start_ns = start_ns
        regions = load_body_regions_with_hash()
        frame = load_airframe_with_hash(spec.airframe)
        policy = load_policy_with_hash(spec.policy, regions.model)
        self.model = CapModel([frame.model], regions.model, policy.model)
        self.artifacts = (
            Artifact.from_loaded("airframe", frame.model.id, frame),
            Artifact.from_loaded("body_regions", "body_regions", regions),
            Artifact.from_loaded("policy", policy.model.id, policy),
        )
        n = spec.n_drones
        self.ids = tuple(f"d{i:02d}" for i in range(n))
        self.fleet = FleetState(self.ids, [0] * n)
        self.detections = DetectionState([Source("cam", 500_000_000)])
        self.timeouts = Timeouts()
        rng = np.random.default_rng(spec.seed)
        lane_y = np.linspace(2.0, HALL_M[1] - 2.0, n) if n > 1 else np.array([HALL_M[1] / 2])
        start_x = rng.uniform(END_X_M[0], END_X_M[0] + 2.0, n)
        self.pos_m = np.column_stack([start_x, lane_y, np.full(n, 1.3)])
        self.vel_mps = np.zeros((n, 3))
        self.target_x_m = np.full(n, END_X_M[1])
        self.dt_s = 1.0 / spec.rate_hz
        self.tick = 0
        self._det_every = max(1, round(spec.rate_hz / spec.detection_rate_hz))
        self.persons = np.array(PERSONS_M)

    def session_info(self, supervisor_id: str = "sim") -> SessionInfo:
        return SessionInfo.from_core(
            supervisor_id,
            self.model,
            self.fleet,
            self.detections,
            self.timeouts,
            self.artifacts,
            {"scenario": self.spec.__dict__},
        )

    def _commands(self) -> np.ndarray:
        """Attraction to the target end of the hall, repulsion from people: a force field."""
        goal = np.column_stack([self.target_x_m, self.pos_m[:, 1], np.full(len(self.ids), 1.3)])
        to_goal = goal - self.pos_m
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
        cmd = to_goal / np.maximum(dist, 1e-9) * np.minimum(8.0, 2.0 * dist)
        for p in self.persons:
            d = self.pos_m - np.array([p[0], p[1], 1.3])
            r = np.linalg.norm(d[:, :2], axis=1, keepdims=True)
            cmd[:, :2] += d[:, :2] / np.maximum(r, 1e-3) * 6.0 / np.maximum(r, 0.5) ** 2
        return cmd

    def step(self, sink: DecisionSink, now_ns: int) -> DecisionBatch:
        t_s = (now_ns - self.start_ns) / SEC
        faults = self.spec.faults
        for i, d in enumerate(self.ids):
            if not (faults and i == 0 and 4.0 <= t_s < 4.5):
                pose = Pose(
                    d,
                    now_ns - 2_000_000,
                    _t3(self.pos_m[i]),
                    (1.0, 0.0, 0.0, 0.0),
                    _t3(self.vel_mps[i]),
                )
                self.fleet.apply_pose(pose, now_ns)
                sink.on_input("pose", f"fleetsafe/drone/{d}/pose", now_ns, pose)
        cmds = self._commands()
        for i, d in enumerate(self.ids):
            key = f"fleetsafe/drone/{d}/cmd_vel"
            if faults and i == len(self.ids) - 1 and self.tick == int(2.0 * self.spec.rate_hz):
                problem = "velocity_mps: must be 3 finite numbers"  # as the service words it
                rej = Rejected(key, d, None, f"cmd_vel: {problem}")
                self.fleet.reject_command(d, problem)
                sink.on_input("rejected", key, now_ns, rej)
                continue
            if faults and i == 1 and 8.0 <= t_s < 8.5:  # the planner goes quiet: stale at 8.2 s
                continue
            cmd = VelocityCommand(d, now_ns - 1_000_000, _t3(cmds[i]))
            self.fleet.apply_command(cmd, now_ns)
            sink.on_input("cmd_vel", key, now_ns, cmd)
        silent = faults and 6.0 <= t_s < 7.0
        if self.tick % self._det_every == 0 and not silent:
            wobble = 0.3 * np.sin(t_s * 0.7 + np.arange(len(self.persons)))
            people = tuple(
                Person(
                    f"p{j}",
                    (float(p[0] + wobble[j]), float(p[1]), 0.0),
                    height_m=1.75,
                    position_sigma_m=0.1,
                )
                for j, p in enumerate(self.persons)
            )
            frame = Detections("cam", now_ns - 30_000_000, people)
            self.detections.apply(frame, now_ns)
            sink.on_input("detections", "fleetsafe/detections/cam", now_ns, frame)
        batch = decide(
            self.model, self.fleet, self.detections.snapshot(now_ns), now_ns, self.timeouts
        )
        sink.on_decisions(batch, range(len(self.ids)))
        self._integrate(batch)
        self.tick += 1
        return batch

    def _integrate(self, batch: DecisionBatch) -> None:
        """The drones follow the limited command with a 0.1 s lag; they turn round at the ends."""
        alpha = min(1.0, self.dt_s / 0.1)
        self.vel_mps += (batch.limited_velocity_mps - self.vel_mps) * alpha
        self.pos_m += self.vel_mps * self.dt_s
        at_end = np.abs(self.pos_m[:, 0] - self.target_x_m) < 0.5
        self.target_x_m = np.where(at_end, sum(END_X_M) - self.target_x_m, self.target_x_m)


def _t3(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def record_scenario(
    out_dir: Path,
    spec: ScenarioSpec,
    duration_s: float,
    start_ns: int,
    session_id: str = "scenario",
    signing_key_file: Path | None = None,
    decision_records: DecisionRecords = "per_drone",
    input_records: InputRecords = "per_input",
) -> Path:
    """Record `duration_s` of the scenario, deterministically: a ManualClock drives the core and
    the recorder, and checkpoints come from explicit flushes every 0.5 s of log time (signed
    with `signing_key_file`, an Ed25519 or HMAC key, when given). Decisions are logged per
    drone unless told otherwise (the service's default is per batch): a scenario log is a test
    fixture that tests edit one decision at a time, and the checked-in one is per drone.
    Poses and commands likewise are logged one record each unless told otherwise."""
    clock = ManualClock(start_ns)
    fleet = SyntheticFleet(spec, start_ns)
    ticks = round(duration_s * spec.rate_hz)
    config = RecorderConfig(
        directory=out_dir,
        flush_interval_s=10.0,
        queue_max_records=max(65536, 8 * ticks),
        signing_key_file=signing_key_file,
        decision_records=decision_records,
        input_records=input_records,
    )
    rec = Recorder(config, fleet.session_info(), clock=clock, session_id=session_id)
    period_ns = round(1e9 / spec.rate_hz)
    flush_every = round(0.5 * spec.rate_hz)
    for k in range(ticks):
        clock.set(start_ns + k * period_ns)
        fleet.step(rec, clock.now_ns())
        if k % flush_every == flush_every - 1:
            rec.flush()
    rec.close()
    (path,) = rec.stats().files
    return path


def record_rotated(
    out_dir: Path,
    spec: ScenarioSpec,
    duration_s: float,
    start_ns: int,
    rotate_s: float,
    flush_ticks: int = 25,
    session_id: str = "rotated",
    signing_key_file: Path | None = None,
    decision_records: DecisionRecords = "per_drone",
    input_records: InputRecords = "per_input",
) -> list[Path]:
    """Like `record_scenario`, flushing every `flush_ticks` ticks and rotating to a new file
    at the first flush `rotate_s` of log time after a file was opened: a rotated set."""
    clock = ManualClock(start_ns)
    fleet = SyntheticFleet(spec, start_ns)
    ticks = round(duration_s * spec.rate_hz)
    config = RecorderConfig(
        directory=out_dir,
        flush_interval_s=10.0,
        queue_max_records=max(65536, 8 * ticks),
        rotate_max_duration_s=rotate_s,
        signing_key_file=signing_key_file,
        decision_records=decision_records,
        input_records=input_records,
    )
    rec = Recorder(config, fleet.session_info(), clock=clock, session_id=session_id)
    period_ns = round(1e9 / spec.rate_hz)
    for k in range(ticks):
        clock.set(start_ns + k * period_ns)
        fleet.step(rec, clock.now_ns())
        if k % flush_ticks == flush_ticks - 1:
            rec.flush()
    rec.close()
    return list(rec.stats().files)
