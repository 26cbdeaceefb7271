"""What the recorder hands its writer process: the sink's items as plain values, and back.

The service's decision process must not spend its interpreter on the log: protobuf encoding,
MCAP chunking, compression and the hash chain all run in the writer process. What crosses is
the least the writer needs to write the same records the in-process recorder writes: each
input as a tuple of its fields, each decision batch as the raw bytes of its arrays' logged
rows with its name tables, all serialized with `marshal` (plain tuples, lists, strings, bytes
and numbers; several times cheaper than pickling the frozen dataclasses and arrays they came
from). Spelling decisions out (labels, per-field lists) is the writer's work: it costs a few
µs a row in the per-batch format (`bench_writer`), and the decision process pays ~0.2 µs per
array per batch instead. Reasons are the exception: the service's outputs have spelled each
published row's already (its limited command and caps carry it), so the batch brings them
along (`Outputs.reasons`), ~0.16 µs a row of packing and marshalling in the decision process
against ~1.4 µs a row of spelling in the writer (`python -m supervisor.recording.bench_writer
--drones 500 --batch 180 --stages`, 18 Dec 13:15 UTC: the writer 6.85 / 6.19 -> 5.02 / 5.23
µs per served command, the files' digest unchanged). Where a caller gives none (tools,
scenarios), the writer spells them as before.

Item tags: "P" pose, "C" command, "D" detections, "R" rejected, "S" a stop event (its
StopEvent record, encoded here: rare and small), "B" a decision batch; "G" where a full queue
began to drop records and "Y" the resync that ends the run (`drops_begin`, `resync`).
"""

from __future__ import annotations

import array
import marshal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Person, Pose, Rejected, VelocityCommand
from supervisor.recording import decision_columns, encoding, schemas
from supervisor.recording.encoding import Record
from supervisor.stops.record import STOP_TOPIC, StopRecord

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
    if isinstance(value, StopRecord):
        return ("S", key, recv_ns, encoding.encode_stop_event(value, recv_ns)[3])
    raise TypeError(f"cannot record {type(value).__name__}")


def drops_begin(stamp_ns: int, dropped_before: int) -> Packed:
    """The item queued where a full queue drops its first record of a run."""
    return ("G", stamp_ns, dropped_before)


def resync(stamp_ns: int, dropped: int, since_ns: int, state: list[Packed]) -> Packed:
    """The item that ends a run of drops: `state`, packed inputs in the order the service met
    them, is every input of the keys that lost one in the run (`RecorderResync`)."""
    return ("Y", stamp_ns, dropped, since_ns, state)


def _drops_begin_record(item: Packed) -> Record:
    m = schemas.RecorderDropsBeginMsg(stamp_ns=item[1], dropped_before=item[2])
    return encoding.DROPS_TOPIC, item[1], "RecorderDropsBegin", m.SerializeToString()


def _resync_record(item: Packed, file_seq: int) -> Record:
    """A `RecorderResync` of the item's inputs, each spelled as its own record would be."""
    _, stamp_ns, dropped, since_ns, state = item
    m = schemas.RecorderResyncMsg(stamp_ns=stamp_ns, dropped_records=dropped, since_ns=since_ns)
    for packed in state:
        for topic, log_time_ns, message, data in unpack(packed):
            m.entries.add(topic=topic, schema=message, log_time_ns=log_time_ns, data=data,
                          file_seq=file_seq, sequence=0)  # fmt: skip
    return encoding.RESYNC_TOPIC, stamp_ns, "RecorderResync", m.SerializeToString()


# DecisionBatch's per-row arrays, in order: (name, dtype, values per row)
_ARRAYS = (
    ("cap_mps", "<f8", 1), ("binding", "<i8", 1), ("flags", "<i8", 1),
    ("platform_cap_mps", "<f8", 1), ("zone_cap_mps", "<f8", 1), ("force_cap_mps", "<f8", 1),
    ("separation_cap_mps", "<f8", 1), ("limited_velocity_mps", "<f8", 3),
    ("limited_yaw_rate_rps", "<f8", 1), ("command_velocity_mps", "<f8", 3),
    ("command_stamp_ns", "<i8", 1), ("pose_stamp_ns", "<i8", 1), ("nearest_person", "<i8", 1),
    ("nearest_distance_m", "<f8", 1), ("region_index", "<i8", 1), ("model_index", "<i8", 1),
    ("impact_tilt_deg", "<f8", 1), ("tilt_deg", "<f8", 1), ("zone_index", "<i8", 1),
    ("stale_source", "<i8", 1),
)  # fmt: skip


_DTYPES = tuple((name, np.dtype(dtype)) for name, dtype, _ in _ARRAYS)


def _bytes(a: Any, dtype: np.dtype[Any]) -> bytes:
    """`np.ascontiguousarray(a, dtype).tobytes()`, without its call when `a` has the dtype
    already (tobytes is C order either way): 8.7 -> 4.3 µs for a batch's 20 columns (10 rows)."""
    return bytes(a.tobytes() if a.dtype == dtype else a.astype(dtype).tobytes())


def pack_decisions(
    batch: DecisionBatch,
    rows: tuple[int, ...],
    batch_seq: int,
    fleet_index: dict[str, int],
    fleet_ids: tuple[str, ...],
    reasons: Sequence[str] | None = None,
) -> Packed:
    """A batch as the writer needs it. Its cost is the decision process's, per batch at 500
    drones (batches recorded by `bench_writer` from `bench loop`'s rig): 15.1 -> 10.6 µs for
    10 commands, 26.8 -> 22.0 for 100 (`_bytes`, and no 500-row list built to find a batch of
    10 a subset). `reasons`: the logged rows' reasons as the outputs spelled them (one per
    row, strings), which the writer then takes instead of spelling each row again; anything
    else is left out and the writer spells them."""
    n = len(batch.drone_ids)
    ids = batch.drone_ids
    if ids == fleet_ids:  # the whole fleet in fleet order: no lookups
        subset, fleet_rows = None, list(rows)
    else:
        all_rows = [fleet_index[d] for d in ids]
        whole = len(all_rows) == len(fleet_index) and all_rows == list(range(len(all_rows)))
        subset = None if whole else all_rows
        fleet_rows = [all_rows[i] for i in rows]
    if rows == tuple(range(n)):
        columns = [_bytes(getattr(batch, name), dtype) for name, dtype in _DTYPES]
        sel_ids, invalid = list(ids), list(batch.invalid_reason)
        stop_index = None if batch.stop_index is None else batch.stop_index.tobytes()
    else:
        idx = np.asarray(rows, dtype=np.int64)
        columns = [_bytes(getattr(batch, name)[idx], dtype) for name, dtype in _DTYPES]
        sel_ids = [ids[i] for i in rows]
        invalid = [batch.invalid_reason[i] for i in rows]
        si = batch.stop_index
        stop_index = None if si is None else np.ascontiguousarray(si[idx], "<i8").tobytes()
    names = (list(batch.person_ids), list(batch.person_sources), list(batch.source_ids),
             list(batch.region_ids), list(batch.zone_ids))  # fmt: skip
    closing = None  # the closing-speed model's columns, where it decided (its reason names them)
    if batch.closing_person is not None and batch.closing_cap_mps is not None:
        sel = np.asarray(rows, dtype=np.int64)
        model = batch.separation_model
        closing = (model if isinstance(model, str) else tuple(model[i] for i in rows),
                   np.ascontiguousarray(batch.closing_person[sel], "<i8").tobytes(),
                   np.ascontiguousarray(batch.closing_cap_mps[sel], "<f8").tobytes())  # fmt: skip
    said = None
    if reasons is not None and len(reasons) == len(rows):
        said = list(reasons)
        if not all(type(r) is str for r in said):
            said = None
    return ("B", batch.now_ns, batch_seq, n, subset, list(rows), fleet_rows, sel_ids, invalid,
            columns, names, closing, stop_index, list(batch.stop_labels), said)  # fmt: skip


def _batch_of(item: Packed, lists: bool = False) -> DecisionBatch:
    """The logged rows of a packed batch, as a DecisionBatch of their own: its columns numpy
    arrays, or with `lists` Python lists (the vectors flat, x, y, z of each row in turn), which
    `decision_columns.encode_batch` takes (its docstring has the figures)."""
    _, now_ns, _, _, _, rows, _, sel_ids, invalid, columns, names, closing = item[:12]
    stop_index, stop_labels = item[12:14]
    k = len(rows)
    arrays: dict[str, Any]
    if lists:
        arrays = {}
        for (name, dtype, _), data in zip(_ARRAYS, columns, strict=True):
            # a vector column flat: x, y, z, x, ...; the record's double columns that no
            # reason reads are copied from their bytes (`encode_batch`), so left empty here
            arrays[name] = [] if name in _UNREAD else _values(data, dtype)
        arrays["stop_index"] = None if stop_index is None else _values(stop_index, "<i8")
    else:
        arrays = {
            name: np.frombuffer(data, dtype).reshape((k, width) if width > 1 else (k,))
            for (name, dtype, width), data in zip(_ARRAYS, columns, strict=True)
        }
        arrays["stop_index"] = None if stop_index is None else np.frombuffer(stop_index, "<i8")
    person_ids, person_sources, source_ids, region_ids, zone_ids = names
    return DecisionBatch(
        now_ns=now_ns, drone_ids=tuple(sel_ids), person_ids=tuple(person_ids),
        person_sources=tuple(person_sources), source_ids=tuple(source_ids),
        region_ids=tuple(region_ids), zone_ids=tuple(zone_ids), invalid_reason=tuple(invalid),
        stop_labels=tuple(stop_labels), **arrays, **_closing_of(closing, lists),
    )  # fmt: skip


# the `Decisions` double columns that `encode_batch` copies from their bytes and neither
# `DecisionBatch.reason` nor the record's limited_speed_mps reads
_UNREAD = frozenset(decision_columns.DOUBLES) - {
    "cap_mps",
    "nearest_distance_m",
    "impact_tilt_deg",
    "limited_velocity_mps",
}
_ARRAY_NAMES = tuple(name for name, _, _ in _ARRAYS)
_ARRAY_CODES = {"<f8": "d", "<i8": "q"}
_SWAP = sys.byteorder != "little"


def _values(data: bytes, dtype: str) -> list[Any]:
    """A little-endian column's bytes as a list (array.array: ~0.25 µs a column cheaper than
    numpy's frombuffer and tolist)."""
    a = array.array(_ARRAY_CODES[dtype], data)
    if _SWAP:
        a.byteswap()
    return a.tolist()


def _closing_of(
    closing: tuple[str | tuple[str, ...], bytes, bytes] | None, lists: bool
) -> dict[str, Any]:
    if closing is None:
        return {}
    model, person, cap = closing
    if lists:
        return {
            "separation_model": model,
            "closing_person": _values(person, "<i8"),
            "closing_cap_mps": _values(cap, "<f8"),
        }
    return {
        "separation_model": model,
        "closing_person": np.frombuffer(person, "<i8"),
        "closing_cap_mps": np.frombuffer(cap, "<f8"),
    }


def unpack(item: Packed, per_batch: bool = False, file_seq: int = 0) -> list[Record]:
    """The records of one packed item, byte for byte those the in-process recorder writes; a
    decision batch as one `Decisions` record when `per_batch`, else a `Decision` per row.
    `file_seq`: the file a resync is written in (its entries say so)."""
    tag = item[0]
    if tag == "B":
        _, _, batch_seq, size, subset, rows, fleet_rows = item[:7]
        if per_batch:
            sub = _batch_of(item, lists=True)
            named = dict(zip(_ARRAY_NAMES, item[9], strict=True))
            doubles = {name: named[name] for name in decision_columns.DOUBLES}
            return [
                decision_columns.encode_batch(
                    sub, rows, fleet_rows, batch_seq, size, subset, doubles, item[14]
                )
            ]
        sub = _batch_of(item)
        logged = encoding.rows_of(sub, range(len(rows)), rows, fleet_rows, batch_seq, size, subset)
        return encoding.encode_decision_rows(logged)
    key, recv_ns = item[1], item[2]
    if tag == "C":
        return [encoding.command_record(schemas.VelocityCommandMsg(), *item[1:])]
    if tag == "P":
        return [encoding.pose_record(schemas.PoseMsg(), *item[1:])]
    if tag == "D":
        persons = tuple(Person(*p) for p in item[5])
        return [encoding.encode_detections(Detections(item[3], item[4], persons), recv_ns, key)]
    if tag == "R":
        rej = Rejected(key, item[4], item[5], item[6])
        return [encoding.encode_rejected(item[3], rej, recv_ns)]
    if tag == "S":
        return [(STOP_TOPIC, recv_ns, "StopEvent", item[3])]
    if tag == "G":
        return [_drops_begin_record(item)]
    if tag == "Y":
        return [_resync_record(item, file_seq)]
    raise ValueError(f"unknown item tag {tag!r}")


class Unpacker:
    """`unpack` as the writer's loop runs it: commands and poses, the most frequent records,
    through one reused message per key (`encoding.KeyedRecords` has the figures). One per
    thread that writes: a protobuf message is not shared between threads. `command(item)` and
    `pose(item)` are the record of a "C" and a "P" item, for a loop that dispatches on the tag
    itself (`writer_loop._Loop._write`)."""

    def __init__(self, per_batch: bool = False, file_seq: Callable[[], int] = lambda: 0) -> None:
        self.per_batch = per_batch
        self.file_seq = file_seq  # the file being written (a resync's entries name it)
        keyed = encoding.KeyedRecords()
        self.command, self.pose = keyed.command, keyed.pose

    def unpack(self, item: Packed) -> list[Record]:
        tag = item[0]
        if tag == "C":
            return [self.command(item)]
        if tag == "P":
            return [self.pose(item)]
        return unpack(item, self.per_batch, self.file_seq() if tag == "Y" else 0)


def dumps(message: Any) -> bytes:
    return marshal.dumps(message)


def loads(blob: bytes) -> Any:
    return marshal.loads(blob)
