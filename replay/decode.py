"""Log messages back into the core's values, with classes built from the log's own schemas.

The audit does not import the recorder: it decodes with the FileDescriptorSet stored in the
file, as any third-party reader would.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from supervisor.core.inputs import Detections, Person, Pose, Rejected, VelocityCommand

InputValue = Pose | VelocityCommand | Detections | Rejected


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


def _v3(m: Any) -> tuple[float, float, float]:
    return (m.x, m.y, m.z)


Decoded = tuple[str, int, InputValue]


def _pose(m: Any) -> Decoded:
    p, q, v = m.position_m, m.orientation_wxyz, m.velocity_mps
    pose = Pose(m.drone_id, m.stamp_ns, (p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z))
    return "pose", m.recv_ns, pose


def _command(m: Any) -> Decoded:
    v = m.velocity_mps
    cmd = VelocityCommand(m.drone_id, m.stamp_ns, (v.x, v.y, v.z), m.yaw_rate_rps)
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


# input schemas (short names) -> (kind, recv_ns, value) of a decoded message
INPUT_DECODERS: dict[str, Callable[[Any], Decoded]] = {
    "Pose": _pose,
    "VelocityCommand": _command,
    "Detections": _detections,
    "Rejected": _rejected,
}


def to_input(schema: str, m: Any) -> Decoded | None:
    """(kind, recv_ns, value) for an input message; None for anything else. `schema` is the
    full name (fleetsafe.log.Pose) or the short one (Pose)."""
    fn = INPUT_DECODERS.get(schema.rsplit(".", 1)[-1])
    return None if fn is None else fn(m)
