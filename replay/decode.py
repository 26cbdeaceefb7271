"""Log messages back into the core's values, with classes built from the log's own schemas.

The audit does not import the recorder: it decodes with the FileDescriptorSet stored in the
file, as any third-party reader would.
"""

from __future__ import annotations

import math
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


def to_input(schema: str, m: Any) -> tuple[str, int, InputValue] | None:
    """(kind, recv_ns, value) for an input message; None for anything else. `schema` is the
    full name (fleetsafe.log.Pose) or the short one (Pose)."""
    short = schema.rsplit(".", 1)[-1] if "." in schema else schema
    if short == "Pose":
        q = m.orientation_wxyz
        pose = Pose(
            m.drone_id, m.stamp_ns, _v3(m.position_m), (q.w, q.x, q.y, q.z), _v3(m.velocity_mps)
        )
        return "pose", m.recv_ns, pose
    if short == "VelocityCommand":
        cmd = VelocityCommand(m.drone_id, m.stamp_ns, _v3(m.velocity_mps), m.yaw_rate_rps)
        return "cmd_vel", m.recv_ns, cmd
    if short == "Detections":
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
    if short == "Rejected":
        rej = Rejected(
            m.key,
            m.drone_id if m.has_drone_id else None,
            m.source_id if m.has_source_id else None,
            m.reason,
        )
        return m.kind, m.recv_ns, rej
    return None
