"""What the recorder hands its writer process: the sink's items as plain values, and back.

The service's decision process must not spend its interpreter on the log: protobuf encoding,
MCAP chunking, compression and the hash chain all run in the writer process. What crosses is
the least the writer needs to write the same records the in-process recorder writes: each
input as a tuple of its fields, each decision batch as its logged rows (`decision_rows`), all
serialized with `marshal` (plain tuples, lists, strings and numbers; several times cheaper
than pickling the frozen dataclasses and numpy arrays they came from).

Item tags: "P" pose, "C" command, "D" detections, "R" rejected, "B" a decision batch.
"""

from __future__ import annotations

import marshal
from collections.abc import Iterable, Iterator
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Person, Pose, Rejected, VelocityCommand
from supervisor.recording import encoding
from supervisor.recording.encoding import Record

Packed = tuple[Any, ...]


def pack_input(kind: str, key: str, recv_ns: int, value: Any) -> Packed:
    if isinstance(value, Pose):
        return ("P", key, recv_ns, value.drone_id, value.stamp_ns,
                tuple(value.position_m), tuple(value.orientation_wxyz),
                tuple(value.velocity_mps))  # fmt: skip
    if isinstance(value, VelocityCommand):
        return ("C", key, recv_ns, value.drone_id, value.stamp_ns,
                tuple(value.velocity_mps), value.yaw_rate_rps)  # fmt: skip
    if isinstance(value, Detections):
        persons = tuple(
            (p.id, tuple(p.position_m), None if p.velocity_mps is None else tuple(p.velocity_mps),
             p.height_m, p.position_sigma_m)
            for p in value.persons
        )  # fmt: skip
        return ("D", key, recv_ns, value.source_id, value.stamp_ns, persons)
    if isinstance(value, Rejected):
        return ("R", key, recv_ns, kind, value.drone_id, value.source_id, value.reason)
    raise TypeError(f"cannot record {type(value).__name__}")


def pack_decisions(
    batch: DecisionBatch, rows: tuple[int, ...], batch_seq: int, fleet_index: dict[str, int]
) -> Packed:
    return ("B", encoding.decision_rows(batch, rows, batch_seq, fleet_index))


def unpack(item: Packed) -> list[Record]:
    """The records of one packed item, byte for byte those the in-process recorder writes."""
    tag = item[0]
    if tag == "B":
        return encoding.encode_decision_rows(item[1])
    key, recv_ns = item[1], item[2]
    if tag == "P":
        return [
            encoding.encode_pose(Pose(item[3], item[4], item[5], item[6], item[7]), recv_ns, key)
        ]
    if tag == "C":
        cmd = VelocityCommand(item[3], item[4], item[5], item[6])
        return [encoding.encode_command(cmd, recv_ns, key)]
    if tag == "D":
        persons = tuple(Person(*p) for p in item[5])
        return [encoding.encode_detections(Detections(item[3], item[4], persons), recv_ns, key)]
    if tag == "R":
        rej = Rejected(key, item[4], item[5], item[6])
        return [encoding.encode_rejected(item[3], rej, recv_ns)]
    raise ValueError(f"unknown item tag {tag!r}")


def dumps(message: Any) -> bytes:
    return marshal.dumps(message)


def loads(blob: bytes) -> Any:
    return marshal.loads(blob)


def records(items: Iterable[Packed]) -> Iterator[Record]:
    for item in items:
        yield from unpack(item)
