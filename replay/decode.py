"""Log messages back into the core's values, with classes built from the log's own schemas.

The audit does not import the recorder: it decodes with the FileDescriptorSet stored in the
file, as any third-party reader would.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError

from replay.reader import LogReader
from supervisor.core.inputs import (
    Detections,
    Person,
    Pose,
    Rejected,
    VelocityCommand,
    new_command,
    new_pose,
)
from supervisor.stops.latch import ZONE, Scope
from supervisor.stops.record import StopRecord

InputValue = Pose | VelocityCommand | Detections | Rejected | StopRecord


class SchemaDecoder:
    """Message classes by schema name, from the schema data met in the log."""

    def __init__(self) -> None:
        self._pools: dict[bytes, descriptor_pool.DescriptorPool] = {}
        self._classes: dict[str, Any] = {}

    def message_class(self, name: str, schema_data: dict[str, bytes]) -> Any:
        cls = self._classes.get(name)
        if cls is None:
            data = schema_data[name]
            pool = self._pools.get(data)
            if pool is None:
                pool = descriptor_pool.DescriptorPool()
                for fd in descriptor_pb2.FileDescriptorSet.FromString(data).file:
                    pool.Add(fd)
                self._pools[data] = pool
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
            self._classes[name] = cls
        return cls

    def decode(self, name: str, data: bytes, schema_data: dict[str, bytes]) -> Any:
        return self.message_class(name, schema_data).FromString(data)


def decoded_records(
    paths: Sequence[Path], schemas: Iterable[str], on_undecodable: Callable[[], None]
) -> Iterator[tuple[str, Any]]:
    """(message name, decoded message) of every record of the named schemas (`Pose`,
    `Decision`, ...), in file order across `paths`, decoded with each log's own schemas; a
    record that does not decode is skipped and `on_undecodable()` called. Truncation tolerant
    like `LogReader`."""
    wanted = frozenset(schemas)
    decoder = SchemaDecoder()
    for path in paths:
        with open(path, "rb") as f:
            reader = LogReader(f)
            for msg in reader.messages():
                name = msg.schema.rsplit(".", 1)[-1]
                if name not in wanted:
                    continue
                try:
                    m = decoder.decode(msg.schema, msg.data, reader.schema_data)
                except DecodeError:
                    on_undecodable()
                    continue
                yield name, m


def _v3(m: Any) -> tuple[float, float, float]:
    return (m.x, m.y, m.z)


Decoded = tuple[str, int, InputValue]


# Built by their slots (`inputs.new_pose`, `new_command`, at about half a constructor's cost):
# a log holds a pose and a command per drone per tick.
def _pose(m: Any) -> Decoded:
    p, q, v = m.position_m, m.orientation_wxyz, m.velocity_mps
    pose = new_pose(m.drone_id, m.stamp_ns, (p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z))
    return "pose", m.recv_ns, pose


def _command(m: Any) -> Decoded:
    v = m.velocity_mps
    cmd = new_command(m.drone_id, m.stamp_ns, (v.x, v.y, v.z), m.yaw_rate_rps)
    return "cmd_vel", m.recv_ns, cmd


def _detections(m: Any) -> Decoded:
    persons = tuple(
        Person(
            p.id,
            _v3(p.position_m),
            _v3(p.velocity_mps) if p.HasField("velocity_mps") else None,
            None if math.isnan(p.height_m) else p.height_m,
            p.position_sigma_m,
        )
        for p in m.persons
    )
    return "detections", m.recv_ns, Detections(m.source_id, m.stamp_ns, persons)


def _rejected(m: Any) -> Decoded:
    rej = Rejected(
        m.key,
        m.drone_id if m.has_drone_id else None,
        m.source_id if m.has_source_id else None,
        m.reason,
    )
    return m.kind, m.recv_ns, rej


def stop_record(m: Any) -> StopRecord:
    """A StopEvent message as the supervisor's `StopRecord`."""
    scope = None
    if m.scope_kind:
        xy = list(m.zone_polygon_xy_m)
        poly = tuple((xy[i], xy[i + 1]) for i in range(0, len(xy) - 1, 2))
        z = tuple(m.zone_z_m) if len(m.zone_z_m) == 2 else (-math.inf, math.inf)
        if m.scope_kind == ZONE:
            scope = Scope(ZONE, m.scope_target, poly, (z[0], z[1]))
        else:
            scope = Scope(m.scope_kind, m.scope_target)
    return StopRecord(
        m.event, m.stop_id, scope, m.action, m.operator_id, m.reason, m.stamp_ns,
        tuple(m.released_stop_ids), m.refusal, m.message, bytes(m.payload),
    )  # fmt: skip


def _stop_event(m: Any) -> Decoded:
    return "stop", m.recv_ns, stop_record(m)


# input schemas (short names) -> (kind, recv_ns, value) of a decoded message
INPUT_DECODERS: dict[str, Callable[[Any], Decoded]] = {
    "Pose": _pose,
    "VelocityCommand": _command,
    "Detections": _detections,
    "Rejected": _rejected,
    "StopEvent": _stop_event,
}


def to_input(schema: str, m: Any) -> Decoded | None:
    """(kind, recv_ns, value) for an input message; None for anything else. `schema` is the
    full name (fleetsafe.log.Pose) or the short one (Pose)."""
    fn = INPUT_DECODERS.get(schema.rsplit(".", 1)[-1])
    return None if fn is None else fn(m)
