"""A decision batch as one `Decisions` record of columns, and back to its `Decision` rows.

The per-drone format (`decision_records = "per_drone"`) writes one `Decision` record per
logged row, on the drone's own channel. The per-batch format (the default) writes one
`Decisions` record per batch on `/fleetsafe/decisions`: the same fields, one packed column
each. It exists for the writer's cost: at 500 drones a `Decision` record per served command
cost the writer ~20 µs of protobuf and MCAP work per row (issue 20; figures in
docs/recording.md), a column per field costs it a few per row. What an auditor or a replay
reads is unchanged: `rows` spells a `Decisions` record back into rows with the fields of the
`Decision` messages the per-drone format would have held for it, value for value
(tests/recording/test_decision_columns.py holds the two formats equal on every row of a faulted
scenario).
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from functools import cache
from itertools import repeat
from math import sqrt
from typing import Any, NamedTuple

from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding, flag_labels
from supervisor.recording import schemas
from supervisor.recording.encoding import Record

DECISIONS_TOPIC = "/fleetsafe/decisions"

_BINDING_LABELS = {int(b): b.label for b in Binding}


def _names(table: Sequence[str], index: list[int]) -> list[str]:
    """`table[i]` for each index, "" for a negative one (none)."""
    return [table[i] if i >= 0 else "" for i in index]


# The `Decisions` columns of doubles that are a DecisionBatch column each under the same name
# (`limited_speed_mps`, computed here, is the other one)
DOUBLES = (
    "cap_mps", "platform_cap_mps", "zone_cap_mps", "force_cap_mps", "separation_cap_mps",
    "limited_velocity_mps", "limited_yaw_rate_rps", "command_velocity_mps",
    "nearest_distance_m", "impact_tilt_deg", "tilt_deg",
)  # fmt: skip


def _varint(v: int) -> bytes:
    out = bytearray()
    while v > 0x7F:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


# a packed repeated field's key: field number, wire type 2 (length-delimited)
_KEYS = {
    f.name: _varint(f.number << 3 | 2) for f in schemas.DecisionsMsg.DESCRIPTOR.fields
}  # fmt: skip


@cache
def _length(n: int) -> bytes:
    """A length's varint, once per length (a batch's columns have a few: 8 and 24 bytes a row)."""
    return _varint(n)


def packed_doubles(columns: dict[str, bytes]) -> bytes:
    """Repeated double fields of a `Decisions` record in protobuf's wire form, from each
    column's little-endian float64 bytes (a packed double field is those bytes behind its key
    and length), for `encode_batch` to parse in one call."""
    return b"".join(
        _KEYS[name] + _length(len(data)) + data for name, data in columns.items() if data
    )


def encode_batch(
    b: DecisionBatch,
    numbers: Sequence[int],
    fleet_rows: Sequence[int],
    batch_seq: int,
    size: int,
    subset: list[int] | None,
    doubles: dict[str, bytes],
    reasons: list[str] | None = None,
) -> Record:
    """Every row of `b` (the logged rows of a batch of `size` rows, as a batch of their own),
    logged as rows `numbers` of that batch, whose drones are at `fleet_rows` of the fleet;
    `subset`: the whole batch's fleet rows when it covered part of the fleet or another order.

    `reasons`: the rows' reasons as the decision process spelled them for its outputs
    (`Outputs.reasons`), the same text as `b.reason(row)`; None: spelled here.

    `doubles`: the bytes (little-endian float64) of `b`'s `DOUBLES` columns, which go into
    the record as they are, parsed from their wire form in one call (`packed_doubles`)
    instead of decoded into lists and extended column by column; of those, `b` holds as
    lists only the ones a reason reads (cap_mps, nearest_distance_m, impact_tilt_deg) and
    limited_velocity_mps (flat: x, y, z of each row in turn), whose norm is limited_speed_mps.
    The same doubles in the same fields: the record's bytes are unchanged
    (test_writer_records holds NaN payloads, -0.0, infinities and subnormals to the bit). With
    the vectors kept flat and the reasons mapped, the writer's "batches' records" went 3.9 /
    4.1 -> 3.3 / 3.3 µs per served command at 100 commands an iteration, 3.4 / 3.5 -> 2.8 /
    2.7 at 500, 7.3 / 7.4 -> 6.9 / 7.0 at 10 (`python -m supervisor.recording.bench_writer
    --batch K --stages`, 500 drones, best of 5, two interleaved rounds).

    The other columns are Python lists, as the
    writer process decodes them (`transfer`): a protobuf column extends from a list at once, and
    `DecisionBatch.reason` indexes a list ~0.8 µs a row faster than a numpy array (2.9 -> 2.1
    µs a row at 500 drones; with the lists' decoding, the writer's CPU per served command went
    15.0 -> 13.9 µs at 100 commands an iteration, `supervisor/recording/bench_writer.py`)."""
    m = schemas.DecisionsMsg(stamp_ns=b.now_ns, batch_seq=batch_seq, batch_size=size)
    if subset is not None:
        m.subset_rows.extend(subset)
    m.row.extend(numbers)
    m.fleet_row.extend(fleet_rows)
    m.drone_id.extend(b.drone_ids)
    codes: list[int] = b.binding  # type: ignore[assignment]  # a list here, see above
    m.binding_code.extend(codes)
    m.binding.extend([_BINDING_LABELS[c] for c in codes])
    m.reason.extend(list(map(b.reason, range(len(codes)))) if reasons is None else reasons)
    lim: list[float] = b.limited_velocity_mps  # type: ignore[assignment]  # flat, see above
    # norm3 of floats, inlined: 4.63 -> 4.49 µs a row for the whole record
    xyz = zip(lim[0::3], lim[1::3], lim[2::3], strict=True)
    m.limited_speed_mps.extend([sqrt(x**2 + y**2 + z**2) for x, y, z in xyz])
    m.MergeFromString(packed_doubles(doubles))
    m.command_stamp_ns.extend(b.command_stamp_ns)
    m.pose_stamp_ns.extend(b.pose_stamp_ns)
    person: list[int] = b.nearest_person  # type: ignore[assignment]
    m.nearest_person_id.extend(_names(b.person_ids, person))
    m.nearest_source_id.extend(_names(b.person_sources, person))
    m.body_region.extend([b.region_ids[r] for r in b.region_index])
    m.zone_id.extend(_names(b.zone_ids, b.zone_index))  # type: ignore[arg-type]
    m.stale_source_id.extend(_names(b.source_ids, b.stale_source))  # type: ignore[arg-type]
    m.flags.extend(b.flags)
    m.model_index.extend(b.model_index)
    return DECISIONS_TOPIC, b.now_ns, "Decisions", m.SerializeToString()


# `Decision` fields that are one column each of `Decisions`, under the same name
_COLUMNS = (
    "drone_id", "row", "cap_mps", "binding", "binding_code", "reason", "platform_cap_mps",
    "zone_cap_mps", "force_cap_mps", "separation_cap_mps", "limited_yaw_rate_rps",
    "limited_speed_mps", "command_stamp_ns", "pose_stamp_ns", "nearest_person_id",
    "nearest_source_id", "nearest_distance_m", "body_region", "impact_tilt_deg", "tilt_deg",
    "zone_id", "stale_source_id", "flags", "model_index", "fleet_row",
)  # fmt: skip
_HEAD = ("stamp_ns", "batch_seq", "batch_rows", "batch_size")
_DERIVED = ("flag_labels", "limited_velocity_mps", "command_velocity_mps", "subset_rows")


class Vector3(NamedTuple):
    x: float
    y: float
    z: float


# One row of a `Decisions` record with the attributes of a `Decision` message (a named tuple:
# spelling a row costs ~1 µs, building a protobuf message ~10, which the audit of a per-batch
# log would pay per row); `as_message` gives the message.
DecisionRow = namedtuple("DecisionRow", _HEAD + _COLUMNS + _DERIVED)  # type: ignore[misc]


class ColumnsError(ValueError):
    """A `Decisions` record whose columns do not all have one entry per row."""


def rows(m: Any) -> list[Any]:
    """The rows of a decoded `Decisions` record, in row order, each a `DecisionRow` with the
    fields of the `Decision` the per-drone format would have written for it. Raises
    ColumnsError when a column's length disagrees with the number of rows (a record that
    decodes but was not written by the recorder)."""
    n = len(m.row)
    columns = [getattr(m, name)[:] for name in _COLUMNS]  # a slice: a list, ~2x list()
    lim, cmd = m.limited_velocity_mps[:], m.command_velocity_mps[:]
    for name, column in zip(_COLUMNS, columns, strict=True):
        if len(column) != n:
            raise ColumnsError(f"Decisions column {name} has {len(column)} entries for {n} rows")
    for name, flat in (("limited_velocity_mps", lim), ("command_velocity_mps", cmd)):
        if len(flat) != 3 * n:
            raise ColumnsError(f"Decisions column {name} has {len(flat)} values for {n} rows")
    subset = [list(m.subset_rows)] + [[]] * (n - 1) if n else []
    derived = (
        [flag_labels(f) for f in columns[_COLUMNS.index("flags")]],
        list(map(Vector3, lim[0::3], lim[1::3], lim[2::3])),
        list(map(Vector3, cmd[0::3], cmd[1::3], cmd[2::3])),
        subset,
    )
    head = (repeat(v, n) for v in (m.stamp_ns, m.batch_seq, n, m.batch_size))
    return list(map(DecisionRow._make, zip(*head, *columns, *derived, strict=True)))


def as_message(row: Any) -> Any:
    """A `DecisionRow` as the `Decision` message (this package's schema) it stands for."""
    d = row._asdict()
    lim, cmd = d.pop("limited_velocity_mps"), d.pop("command_velocity_mps")
    m = schemas.DecisionMsg(**d)
    v = m.limited_velocity_mps
    v.x, v.y, v.z = lim
    v = m.command_velocity_mps
    v.x, v.y, v.z = cmd
    return m
