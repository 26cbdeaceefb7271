"""A generated scenario, run in-process: a simulated fleet and its people through the core.

Deterministic from the scenario and its seed: log time only (a `ManualClock`), detection noise
from the seed (replay/scenarios/world.py), no zenoh, no threads but the recorder's. Each tick (at
the scenario's `rate_hz`) every drone sends its pose (unless in a pose dropout) and its
mission's velocity command, detector frames arrive when their latency has passed, each
supervisor decides for its drones, and the drones follow their limited command with a 0.1 s
lag. Poses and commands are written into the fleet state as arrays (`FleetState.apply_poses`,
the service's per-input `apply_pose` for many drones at once). With `record_dir`, every
supervisor also writes the compliance log `fleetsafe run` would have written (the same
`Recorder`, with the same records, one per input), so `audit` and `replay` read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from profiles.models import Policy
from replay.scenarios.loading import Resolved, ScenarioError
from replay.scenarios.series import DecisionSeries, SeriesBuilder
from replay.scenarios.world import Missions, Walker, detector_frames
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.clock import ManualClock
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Pose, VelocityCommand
from supervisor.core.state import NEVER, DetectionState, FleetState, Source
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder
from supervisor.recording.session import JSON, Artifact, SessionInfo

F64 = npt.NDArray[np.float64]
SEC = 1_000_000_000
LAG_S = 0.1  # the drones' velocity response (first order)
POSE_AGE_NS = 2_000_000  # a pose is 2 ms old on arrival, a command 1 ms
CMD_AGE_NS = 1_000_000
FLUSH_S = 0.5  # the recorder checkpoints every 0.5 s of log time
_LEVEL = np.array([1.0, 0.0, 0.0, 0.0])  # the drones fly level (identity orientation)


@dataclass
class RunOutput:
    series: DecisionSeries
    logs: list[Path] = field(default_factory=list)  # one per supervisor, when recorded


def _ns(s: float) -> int:
    return round(s * SEC)


# --------------------------------------------------------------------------- the cap model


def cap_model(res: Resolved) -> tuple[CapModel, list[Artifact], list[int]]:
    """The model in force, the artifacts a log attaches, and each drone's airframe index."""
    from profiles.loading import load_body_regions_with_hash, load_policy_with_hash

    sc = res.scenario
    regions = res.regions or load_body_regions_with_hash()
    base = res.policy if res.policy is not None else load_policy_with_hash("default")
    policy = base if isinstance(base, Policy) else base.model
    inline = isinstance(base, Policy) or bool(sc.zones)
    if sc.zones:
        try:
            doc = policy.model_dump()
            doc["zones"] = [*doc["zones"], *(z.model_dump() for z in sc.zones)]
            policy = Policy.model_validate(doc)
        except ValueError as exc:
            raise ScenarioError(f"{res.origin}: zones: {exc}") from None
    order: list[str] = []  # airframe refs, in first-use order
    for d in sc.drones:
        if d.airframe not in order:
            order.append(d.airframe)
    frames = [res.airframes[r] for r in order]
    ids = [f.model.id for f in frames]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{res.origin}: drones: two airframe files share an id: {ids}")
    model = CapModel([f.model for f in frames], regions.model, policy)
    arts = [Artifact.from_loaded("airframe", f.model.id, f) for f in frames]
    arts.append(Artifact.from_loaded("body_regions", "body_regions", regions))
    if inline or isinstance(base, Policy):
        data = policy.model_dump_json().encode()
        arts.append(Artifact("policy", policy.id, JSON, data, f"{res.origin}: policy"))
    else:
        arts.append(Artifact.from_loaded("policy", policy.id, base))
    index = []
    for d in sc.drones:
        index.extend([order.index(d.airframe)] * d.count)
    return model, arts, index


# --------------------------------------------------------------------------- the run


@dataclass
class _Supervisor:
    id: str
    rows: npt.NDArray[np.int64]  # scenario drone indices it decides for
    row_list: list[int]  # the same, as a list
    local: npt.NDArray[np.int64]  # its fleet's rows, 0..n-1
    fleet: FleetState
    detections: DetectionState
    recorder: Recorder | None = None


def run_generated(res: Resolved, record_dir: Path | None = None) -> RunOutput:
    sc = res.scenario
    model, artifacts, airframe_index = cap_model(res)
    ids = sc.drone_ids()
    n = len(ids)
    owner: list[str] = []
    for d in sc.drones:
        owner.extend(
            [d.supervisor or (sc.supervisors[0].id if sc.supervisors else "sim")] * d.count
        )
    sup_ids = [s.id for s in sc.supervisors] or ["sim"]
    sources = tuple(Source(s.id, _ns(s.timeout_s), s.coverage_xy_m, s.required) for s in sc.sources)
    t = sc.timeouts
    timeouts = Timeouts(_ns(t.pose_s), _ns(t.command_s), _ns(t.detection_s))
    clock = ManualClock(sc.start_ns)
    sups: list[_Supervisor] = []
    for sid in sup_ids:
        rows = np.array([i for i in range(n) if owner[i] == sid], dtype=np.int64)
        if len(rows) == 0:
            continue
        fleet = FleetState([ids[i] for i in rows], [airframe_index[i] for i in rows])
        detections = DetectionState(sources, timeouts.detection_ns)
        sups.append(_Supervisor(sid, rows, rows.tolist(), np.arange(len(rows)), fleet, detections))
    if record_dir is not None:
        for s in sups:
            out = record_dir if len(sups) == 1 else record_dir / s.id
            out.mkdir(parents=True, exist_ok=True)
            info = SessionInfo.from_core(
                s.id,
                model,
                s.fleet,
                s.detections,
                timeouts,
                artifacts,
                {"scenario": sc.name, "seed": sc.seed, "rate_hz": sc.rate_hz},
            )
            config = RecorderConfig(
                directory=out,
                file_prefix=sc.name.replace(".", "_"),
                flush_interval_s=10.0,
                queue_max_records=2**31 - 1,  # a generated run waits for its writer
                writer="thread",
            )
            s.recorder = Recorder(config, info, clock=clock, session_id=f"{sc.name}-{s.id}")
    walkers = [Walker(p) for p in sc.people]
    events: list[tuple[int, Detections]] = []
    for spec in sc.sources:
        events.extend(detector_frames(spec, walkers, sc.duration_s, sc.start_ns, sc.seed))
    events.sort(key=lambda e: e[0])
    missions = Missions(sc)
    pos = missions.start_m.copy()
    vel = np.zeros((n, 3))
    dropouts = [(ids.index(p.drone), _ns(p.start_s), _ns(p.end_s)) for p in sc.pose_dropouts]
    keep = any(e.check == "identical_to_golden" for e in sc.expect)
    builder = SeriesBuilder(
        model, timeouts, sources, tuple(ids), sc.start_ns, sc.watchdog_hz, keep_fields=keep
    )
    fresh = {s.id: int(NEVER) for s in sources}
    period_ns = round(SEC / sc.rate_hz)
    ticks = round(sc.duration_s * sc.rate_hz)
    dt_s = period_ns / SEC
    alpha = min(1.0, dt_s / LAG_S)
    flush_every = max(1, round(FLUSH_S * sc.rate_hz))
    ev = 0
    try:
        for k in range(ticks):
            now = sc.start_ns + k * period_ns
            clock.set(now)
            rel = now - sc.start_ns
            cmds = missions.commands(pos)
            out_vel = np.zeros((n, 3))
            while ev < len(events) and events[ev][0] <= now:
                frame = events[ev][1]
                ev += 1
                fresh[frame.source_id] = max(fresh[frame.source_id], min(frame.stamp_ns, now))
                for s in sups:
                    s.detections.apply(frame, now)
                    if s.recorder is not None:
                        key = f"fleetsafe/detections/{frame.source_id}"
                        s.recorder.on_input("detections", key, now, frame)
            builder.instant(now, fresh)
            silent = frozenset(j for j, a, b in dropouts if a <= rel < b)
            for s in sups:
                _ingest(s, ids, pos, vel, cmds, now, silent)
                batch = decide(model, s.fleet, s.detections.snapshot(now), now, timeouts)
                if s.recorder is not None:
                    s.recorder.on_decisions(batch, range(len(s.rows)))
                builder.add_batch(batch, s.fleet.airframe_index, s.fleet.position_m)
                out_vel[s.rows] = batch.limited_velocity_mps
            vel += (out_vel - vel) * alpha
            pos += vel * dt_s
            if k % flush_every == flush_every - 1:
                for s in sups:
                    if s.recorder is not None:
                        s.recorder.flush()
    finally:
        for s in sups:
            if s.recorder is not None:
                s.recorder.close()
    logs: list[Path] = []
    for s in sups:
        if s.recorder is not None:
            stats = s.recorder.stats()
            if stats.error is not None or stats.dropped:
                raise ScenarioError(
                    f"{res.origin}: the log of supervisor {s.id} is incomplete: "
                    f"{stats.error or f'{stats.dropped} records dropped'}"
                )
            logs.extend(stats.files)
    return RunOutput(builder.finish(), logs)


def _ingest(
    s: _Supervisor,
    ids: list[str],
    pos: F64,
    vel: F64,
    cmds: F64,
    now: int,
    silent: frozenset[int],
) -> None:
    """Each of the supervisor's drones sends its pose (unless it is in a dropout: `silent`)
    and its command, received now. They are applied as arrays (`FleetState.apply_poses`, the
    service's `apply_pose` for many drones at once); a recorded run logs them one `Pose` and
    one `VelocityCommand` per drone, which replaying the log applies one by one."""
    local = s.local
    if silent:
        local = np.array([k for k, i in enumerate(s.row_list) if i not in silent], dtype=np.int64)
    sending = s.rows[local]
    pose_ns, cmd_ns = now - POSE_AGE_NS, now - CMD_AGE_NS
    s.fleet.apply_poses(local, pos[sending], _LEVEL, vel[sending], pose_ns, now)
    s.fleet.apply_commands(s.local, cmds[s.rows], cmd_ns, now)
    rec = s.recorder
    if rec is None:
        return
    pos_l, vel_l, cmds_l = pos.tolist(), vel.tolist(), cmds.tolist()
    for i in s.row_list:
        d = ids[i]
        if i not in silent:
            px, py, pz = pos_l[i]
            vx, vy, vz = vel_l[i]
            pose = Pose(d, pose_ns, (px, py, pz), (1.0, 0.0, 0.0, 0.0), (vx, vy, vz))
            rec.on_input("pose", f"fleetsafe/drone/{d}/pose", now, pose)
        cx, cy, cz = cmds_l[i]
        cmd = VelocityCommand(d, cmd_ns, (cx, cy, cz))
        rec.on_input("cmd_vel", f"fleetsafe/drone/{d}/cmd_vel", now, cmd)
