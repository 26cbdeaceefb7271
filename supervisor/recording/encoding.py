"""Inputs and decisions as (topic, log_time_ns, protobuf bytes): the log's records.

Topics: one channel per drone per stream, so a viewer can pick a drone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Pose, Rejected, VelocityCommand
from supervisor.core.reasons import Binding, flag_labels
from supervisor.recording import schemas
from supervisor.stops.record import STOP_TOPIC, StopRecord

CHECKPOINT_TOPIC = "/fleetsafe/checkpoint"
SESSION_TOPIC = "/fleetsafe/session"
REJECTED_TOPIC = "/fleetsafe/rejected"
GAP_TOPIC = "/fleetsafe/recorder_gap"  # a restarted writer's first record: what was lost
SNAPSHOT_TOPIC = "/fleetsafe/snapshot"
DROPS_TOPIC = "/fleetsafe/recorder_drops"  # where a full queue began to drop records
RESYNC_TOPIC = "/fleetsafe/recorder_resync"  # the end of that run: the inputs it dropped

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


def norm3(v: Sequence[float]) -> float:
    return math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)


def encode_pose(p: Pose, recv_ns: int, key: str = "") -> Record:
    return pose_record(schemas.PoseMsg(), key, recv_ns, p.drone_id, p.stamp_ns, p.position_m,
                       p.orientation_wxyz, p.velocity_mps)  # fmt: skip


def pose_record(
    m: Any,
    key: str,
    recv_ns: int,
    drone_id: str,
    stamp_ns: int,
    position_m: Sequence[float],
    orientation_wxyz: Sequence[float],
    velocity_mps: Sequence[float],
) -> Record:
    """A pose's record from its fields, through `m`, a `PoseMsg` fresh or reused: every field
    is assigned, so a reused message keeps nothing of the record before (its vectors are
    present either way: assigning a field of a fresh one makes it present, zeros too).

    What it pays for in the writer process (`python -m supervisor.recording.bench_writer`: its
    loop on a stream recorded from `bench loop`'s rig, 500 drones, 100 commands an iteration):
    encoding the tuples `transfer` packs
    straight into the message, without building the `Pose` or `VelocityCommand` first, cut its
    CPU per served command 16.0 -> 15.0 µs (the dataclass and the helper calls were ~1.3 µs a
    command record); reusing one message per writer (`transfer.Unpacker`) instead of building
    one per record, 2.4 -> 1.6 µs a command record."""
    m.recv_ns, m.stamp_ns, m.drone_id, m.key = recv_ns, stamp_ns, drone_id, key
    v = m.position_m
    v.x, v.y, v.z = float(position_m[0]), float(position_m[1]), float(position_m[2])
    q, o = m.orientation_wxyz, orientation_wxyz  # by index, no generator: 3.8 -> 3.3 µs a pose
    q.w, q.x, q.y, q.z = float(o[0]), float(o[1]), float(o[2]), float(o[3])
    x, y, z = float(velocity_mps[0]), float(velocity_mps[1]), float(velocity_mps[2])
    v = m.velocity_mps
    v.x, v.y, v.z = x, y, z
    m.speed_mps = math.sqrt(x**2 + y**2 + z**2)  # norm3, inlined
    return f"/drone/{drone_id}/pose", recv_ns, "Pose", m.SerializeToString()


def encode_command(c: VelocityCommand, recv_ns: int, key: str = "") -> Record:
    return command_record(schemas.VelocityCommandMsg(), key, recv_ns, c.drone_id, c.stamp_ns,
                          c.velocity_mps, c.yaw_rate_rps)  # fmt: skip


def command_record(
    m: Any,
    key: str,
    recv_ns: int,
    drone_id: str,
    stamp_ns: int,
    velocity_mps: Sequence[float],
    yaw_rate_rps: float,
) -> Record:
    """A command's record from its fields, through `m`, a `VelocityCommandMsg` fresh or reused
    (see `pose_record`)."""
    m.recv_ns, m.stamp_ns, m.drone_id, m.key = recv_ns, stamp_ns, drone_id, key
    m.yaw_rate_rps = yaw_rate_rps
    x, y, z = float(velocity_mps[0]), float(velocity_mps[1]), float(velocity_mps[2])
    v = m.velocity_mps
    v.x, v.y, v.z = x, y, z
    m.speed_mps = math.sqrt(x**2 + y**2 + z**2)  # norm3, inlined
    return f"/drone/{drone_id}/cmd_vel", recv_ns, "VelocityCommand", m.SerializeToString()


class KeyedRecords:
    """Pose and command records of `transfer`'s packed "P" and "C" items, through one reused
    message per input key: the message keeps its drone id and key from one record to the next
    on that key (and the record's topic and its vectors' submessages are kept with it), so a
    record assigns only what changes, from the item itself (no argument tuple). Every other
    field is assigned every time, as in `pose_record`, so the bytes are those of a fresh
    message (test_writer_records holds them to `encode_pose` and `encode_command` with odd
    values, keys reused).

    What it pays for: with the loop's direct calls (`writer_loop._Loop._write`), the writer's
    "inputs' records" went 3.5 / 3.5 -> 2.7 / 2.8 µs per served command (two string fields,
    an f-string topic, an argument tuple and a one-record list less a record; `python -m
    supervisor.recording.bench_writer --batch 100 --stages`, 500 drones, best of 5, two
    interleaved rounds; the same at 10 and 500 commands an iteration); keeping the vectors'
    submessages, 2.61 / 2.74 -> 2.35 / 2.30 (same command, two interleaved rounds). Memory: a
    message per key with an accepted pose or command (the fleet's keys); a writer that meets
    more than MAX_KEYS forgets them all and starts again."""

    MAX_KEYS = 65_536

    def __init__(self) -> None:
        # key -> (message, drone, topic, its vectors' submessages)
        self._commands: dict[str, tuple[Any, ...]] = {}
        self._poses: dict[str, tuple[Any, ...]] = {}

    @staticmethod
    def _fresh(
        table: dict[str, tuple[Any, ...]],
        m: Any,
        key: str,
        drone_id: str,
        topic: str,
        vectors: tuple[str, ...],
    ) -> tuple[Any, ...]:
        """A message for `key`'s records, its drone id and key set, and its vectors made
        present (as every record's are) and kept: getting a submessage costs ~0.3 µs."""
        if len(table) >= KeyedRecords.MAX_KEYS:
            table.clear()
        m.drone_id, m.key = drone_id, key
        subs = []
        for name in vectors:
            sub = getattr(m, name)
            sub.SetInParent()
            subs.append(sub)
        hit = table[key] = (m, drone_id, topic, *subs)
        return hit

    def command(self, item: Sequence[Any]) -> Record:
        """A "C" item's record: (tag, key, recv_ns, drone_id, stamp_ns, velocity, yaw rate)."""
        _, key, recv_ns, drone_id, stamp_ns, velocity_mps, yaw_rate_rps = item
        hit = self._commands.get(key)
        if hit is None or hit[1] != drone_id:
            hit = self._fresh(self._commands, schemas.VelocityCommandMsg(), key, drone_id,
                              cmd_topic(drone_id), ("velocity_mps",))  # fmt: skip
        m, _, _, v = hit
        m.recv_ns, m.stamp_ns, m.yaw_rate_rps = recv_ns, stamp_ns, yaw_rate_rps
        x, y, z = float(velocity_mps[0]), float(velocity_mps[1]), float(velocity_mps[2])
        v.x, v.y, v.z = x, y, z
        m.speed_mps = math.sqrt(x**2 + y**2 + z**2)  # norm3, inlined
        return hit[2], recv_ns, "VelocityCommand", m.SerializeToString()

    def pose(self, item: Sequence[Any]) -> Record:
        """A "P" item's record: (tag, key, recv_ns, drone_id, stamp_ns, position,
        orientation, velocity)."""
        _, key, recv_ns, drone_id, stamp_ns, position_m, o, velocity_mps = item
        hit = self._poses.get(key)
        if hit is None or hit[1] != drone_id:
            hit = self._fresh(self._poses, schemas.PoseMsg(), key, drone_id, pose_topic(drone_id),
                              ("position_m", "orientation_wxyz", "velocity_mps"))  # fmt: skip
        m, _, _, p, q, v = hit
        m.recv_ns, m.stamp_ns = recv_ns, stamp_ns
        p.x, p.y, p.z = float(position_m[0]), float(position_m[1]), float(position_m[2])
        q.w, q.x, q.y, q.z = float(o[0]), float(o[1]), float(o[2]), float(o[3])
        x, y, z = float(velocity_mps[0]), float(velocity_mps[1]), float(velocity_mps[2])
        v.x, v.y, v.z = x, y, z
        m.speed_mps = math.sqrt(x**2 + y**2 + z**2)  # norm3, inlined
        return hit[2], recv_ns, "Pose", m.SerializeToString()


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


def encode_stop_event(r: StopRecord, recv_ns: int) -> Record:
    m = schemas.StopEventMsg(
        recv_ns=recv_ns, event=r.event, stop_id=r.stop_id, action=r.action,
        operator_id=r.operator_id, reason=r.reason, stamp_ns=r.stamp_ns, refusal=r.refusal,
        message=r.message, payload=r.payload,
    )  # fmt: skip
    if r.scope is not None:
        m.scope_kind, m.scope_target = r.scope.kind, r.scope.target
        m.zone_polygon_xy_m.extend(c for xy in r.scope.polygon for c in xy)
        if r.scope.polygon:
            m.zone_z_m.extend(r.scope.z_m)
    m.released_stop_ids.extend(r.released)
    return STOP_TOPIC, recv_ns, "StopEvent", m.SerializeToString()


_BINDING_LABELS = {int(b): b.label for b in Binding}


# One logged decision as plain values, in DecisionMsg's field order below: what crosses to the
# recorder's writer process (marshal-able), and what `encode_decision_rows` serializes.
DecisionRow = tuple[Any, ...]
DecisionRows = tuple[int, int, int, int, list[int] | None, list[DecisionRow]]
_ROW_FIELDS = (
    "drone_id", "row", "cap_mps", "binding", "binding_code", "reason", "platform_cap_mps",
    "zone_cap_mps", "force_cap_mps", "separation_cap_mps", "limited_yaw_rate_rps",
    "limited_speed_mps", "command_stamp_ns", "pose_stamp_ns", "nearest_person_id",
    "nearest_source_id", "nearest_distance_m", "body_region", "impact_tilt_deg", "tilt_deg",
    "zone_id", "stale_source_id", "flags", "flag_labels", "model_index", "fleet_row",
)  # fmt: skip


def decision_rows(
    batch: DecisionBatch, rows: Sequence[int], batch_seq: int, fleet_index: dict[str, int]
) -> DecisionRows:
    """The logged rows of a batch as plain values: (stamp_ns, batch_seq, rows logged, batch
    size, the batch's fleet rows when it is a subset or reordered, else None, one tuple per row
    in _ROW_FIELDS order followed by the limited and commanded velocities)."""
    fleet_rows = [fleet_index[d] for d in batch.drone_ids]
    # a subset, or the whole fleet in another order (decide(..., rows=served) in arrival order)
    subset = fleet_rows if fleet_rows != list(range(len(fleet_index))) else None
    return rows_of(
        batch, rows, rows, [fleet_rows[i] for i in rows], batch_seq, len(batch.drone_ids), subset
    )


def rows_of(
    b: DecisionBatch,
    rows: Sequence[int],
    numbers: Sequence[int],
    fleet_rows: Sequence[int],
    batch_seq: int,
    size: int,
    subset: list[int] | None,
) -> DecisionRows:
    """`decision_rows` for rows `rows` of `b`, logged as rows `numbers` of a batch of `size`
    rows whose fleet rows are `fleet_rows` (the writer process holds only the logged rows)."""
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
    out: list[DecisionRow] = []
    for i, number, fleet_row in zip(rows, numbers, fleet_rows, strict=True):
        p, z, s, code, bits = person[i], zone_i[i], stale[i], binding[i], flags[i]
        lim = lim_all[i]
        out.append(
            (
                b.drone_ids[i], int(number), cap[i], _BINDING_LABELS[code], code, b.reason(i),
                plat[i], zone[i], force[i], sep[i], yaw[i], norm3(lim), cmd_t[i], pose_t[i],
                b.person_ids[p] if p >= 0 else "", b.person_sources[p] if p >= 0 else "",
                dist[i], b.region_ids[region[i]], itilt[i], tilt[i],
                b.zone_ids[z] if z >= 0 else "", b.source_ids[s] if s >= 0 else "",
                bits, flag_labels(bits), model[i], fleet_row, lim, cmd_all[i],
            )
        )  # fmt: skip
    return b.now_ns, batch_seq, len(rows), size, subset, out


def encode_decision_rows(rows: DecisionRows) -> list[Record]:
    """One `Decision` record per row of `decision_rows`; a batch decided for part of the fleet
    names its fleet rows on its first record."""
    t, batch_seq, n_rows, size, subset, data = rows
    out: list[Record] = []
    n_fields = len(_ROW_FIELDS)
    for values in data:
        m = schemas.DecisionMsg(
            stamp_ns=t,
            batch_seq=batch_seq,
            batch_rows=n_rows,
            batch_size=size,
            **dict(zip(_ROW_FIELDS, values[:n_fields], strict=True)),
        )
        if subset is not None and not out:
            m.subset_rows.extend(subset)
        _set3(m.limited_velocity_mps, values[n_fields])
        _set3(m.command_velocity_mps, values[n_fields + 1])
        out.append((decision_topic(values[0]), t, "Decision", m.SerializeToString()))
    return out


def encode_decisions(
    batch: DecisionBatch, rows: Sequence[int], batch_seq: int, fleet_index: dict[str, int]
) -> list[Record]:
    """One `Decision` per logged row; the rows of a batch are written consecutively."""
    return encode_decision_rows(decision_rows(batch, rows, batch_seq, fleet_index))
