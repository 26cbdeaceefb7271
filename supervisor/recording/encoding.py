"""Inputs and decisions as (topic, log_time_ns, protobuf bytes): the log's records.

Topics: one channel per drone per stream, so a viewer can pick a drone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Pose, Rejected, VelocityCommand
from supervisor.core.reasons import Binding, flag_labels
from supervisor.recording import schemas

CHECKPOINT_TOPIC = "/fleetsafe/checkpoint"
SESSION_TOPIC = "/fleetsafe/session"
REJECTED_TOPIC = "/fleetsafe/rejected"
SNAPSHOT_TOPIC = "/fleetsafe/snapshot"

Record = tuple[str, int, str, bytes]  # (topic, log_time_ns, schema message name, data)


def pose_topic(drone_id: str) -> str:
    return f"/drone/{drone_id}/pose"


def cmd_topic(drone_id: str) -> str:
    return f"/drone/{drone_id}/cmd_vel"


def decision_topic(drone_id: str) -> str:
    return f"/drone/{drone_id}/decision"


def detections_topic(source_id: str) -> str:
    return f"/detections/{source_id}"


def _set3(msg: object, v: Sequence[float]) -> None:
    msg.x, msg.y, msg.z = float(v[0]), float(v[1]), float(v[2])  # type: ignore[attr-defined]


def _norm(v: Sequence[float]) -> float:
    return math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)


def encode_pose(p: Pose, recv_ns: int, key: str = "") -> Record:
    m = schemas.PoseMsg(recv_ns=recv_ns, stamp_ns=p.stamp_ns, drone_id=p.drone_id, key=key)
    _set3(m.position_m, p.position_m)
    q = m.orientation_wxyz
    q.w, q.x, q.y, q.z = (float(c) for c in p.orientation_wxyz)
    _set3(m.velocity_mps, p.velocity_mps)
    m.speed_mps = _norm(p.velocity_mps)
    return pose_topic(p.drone_id), recv_ns, "Pose", m.SerializeToString()


def encode_command(c: VelocityCommand, recv_ns: int, key: str = "") -> Record:
    m = schemas.VelocityCommandMsg(
        recv_ns=recv_ns,
        stamp_ns=c.stamp_ns,
        drone_id=c.drone_id,
        yaw_rate_rps=c.yaw_rate_rps,
        key=key,
    )
    _set3(m.velocity_mps, c.velocity_mps)
    m.speed_mps = _norm(c.velocity_mps)
    return cmd_topic(c.drone_id), recv_ns, "VelocityCommand", m.SerializeToString()


def encode_detections(d: Detections, recv_ns: int, key: str = "") -> Record:
    m = schemas.DetectionsMsg(recv_ns=recv_ns, stamp_ns=d.stamp_ns, source_id=d.source_id, key=key)
    for p in d.persons:
        pm = m.persons.add(id=p.id, position_sigma_m=p.position_sigma_m)
        pm.height_m = math.nan if p.height_m is None else p.height_m
        _set3(pm.position_m, p.position_m)
        if p.velocity_mps is not None:
            _set3(pm.velocity_mps, p.velocity_mps)
    return detections_topic(d.source_id), recv_ns, "Detections", m.SerializeToString()


def encode_rejected(kind: str, r: Rejected, recv_ns: int) -> Record:
    m = schemas.RejectedMsg(
        recv_ns=recv_ns,
        kind=kind,
        key=r.key,
        reason=r.reason,
        drone_id=r.drone_id or "",
        source_id=r.source_id or "",
        has_drone_id=r.drone_id is not None,
        has_source_id=r.source_id is not None,
    )
    return REJECTED_TOPIC, recv_ns, "Rejected", m.SerializeToString()


_BINDING_LABELS = {int(b): b.label for b in Binding}


def encode_decisions(
    batch: DecisionBatch, rows: Sequence[int], batch_seq: int, fleet_index: dict[str, int]
) -> list[Record]:
    """One `Decision` per logged row; the rows of a batch are written consecutively. A batch
    decided for part of the fleet names its fleet rows on its first record."""
    out: list[Record] = []
    t = batch.now_ns
    n_rows = len(rows)
    size = len(batch.drone_ids)
    fleet_rows = [fleet_index[d] for d in batch.drone_ids]
    # a subset, or the whole fleet in another order (decide(..., rows=served) in arrival order)
    subset = fleet_rows if fleet_rows != list(range(len(fleet_index))) else None
    b = batch
    # columns as Python lists once per batch: cheaper than indexing numpy scalars per field
    cap, plat, zone, force, sep = (
        a.tolist()
        for a in (
            b.cap_mps,
            b.platform_cap_mps,
            b.zone_cap_mps,
            b.force_cap_mps,
            b.separation_cap_mps,
        )
    )
    yaw, dist, itilt, tilt = (
        a.tolist()
        for a in (b.limited_yaw_rate_rps, b.nearest_distance_m, b.impact_tilt_deg, b.tilt_deg)
    )
    binding, flags, person, zone_i, stale, region, model, cmd_t, pose_t = (
        a.tolist()
        for a in (
            b.binding,
            b.flags,
            b.nearest_person,
            b.zone_index,
            b.stale_source,
            b.region_index,
            b.model_index,
            b.command_stamp_ns,
            b.pose_stamp_ns,
        )
    )
    lim_all = b.limited_velocity_mps.tolist()
    cmd_all = b.command_velocity_mps.tolist()
    for i in rows:
        p, z, s, code, bits = person[i], zone_i[i], stale[i], binding[i], flags[i]
        lim = lim_all[i]
        m = schemas.DecisionMsg(
            stamp_ns=t,
            drone_id=b.drone_ids[i],
            batch_seq=batch_seq,
            row=int(i),
            batch_rows=n_rows,
            cap_mps=cap[i],
            binding=_BINDING_LABELS[code],
            binding_code=code,
            reason=b.reason(i),
            platform_cap_mps=plat[i],
            zone_cap_mps=zone[i],
            force_cap_mps=force[i],
            separation_cap_mps=sep[i],
            limited_yaw_rate_rps=yaw[i],
            limited_speed_mps=_norm(lim),
            command_stamp_ns=cmd_t[i],
            pose_stamp_ns=pose_t[i],
            nearest_person_id=b.person_ids[p] if p >= 0 else "",
            nearest_source_id=b.person_sources[p] if p >= 0 else "",
            nearest_distance_m=dist[i],
            body_region=b.region_ids[region[i]],
            impact_tilt_deg=itilt[i],
            tilt_deg=tilt[i],
            zone_id=b.zone_ids[z] if z >= 0 else "",
            stale_source_id=b.source_ids[s] if s >= 0 else "",
            flags=bits,
            flag_labels=flag_labels(bits),
            model_index=model[i],
            fleet_row=fleet_rows[i],
            batch_size=size,
        )
        if subset is not None and not out:
            m.subset_rows.extend(subset)
        _set3(m.limited_velocity_mps, lim)
        _set3(m.command_velocity_mps, cmd_all[i])
        out.append((decision_topic(b.drone_ids[i]), t, "Decision", m.SerializeToString()))
    return out
