"""A decision batch as one `Decisions` record of columns, and back to its `Decision` rows.

The per-drone format (`decision_records = "per_drone"`) writes one `Decision` record per
logged row, on the drone's own channel. The per-batch format (the default) writes one
`Decisions` record per batch on `/fleetsafe/decisions`: the same fields, one packed column
each. It exists for the writer's cost: at 500 drones a `Decision` record per served command
cost the writer ~20 µs of protobuf and MCAP work per row (issue 20; figures in
docs/recording.md), a column per field costs it a few per row. What an auditor or a replay
reads is unchanged: `rows` spells a `Decisions` record back into the `Decision` messages the
per-drone format would have held for it, field for field (tests/recording/test_decision_columns.py
holds the two formats equal on every row of a faulted scenario).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding, flag_labels
from supervisor.recording import schemas
from supervisor.recording.encoding import Record, norm3

DECISIONS_TOPIC = "/fleetsafe/decisions"

_BINDING_LABELS = {int(b): b.label for b in Binding}


def _names(table: Sequence[str], index: list[int]) -> list[str]:
    """`table[i]` for each index, "" for a negative one (none)."""
    return [table[i] if i >= 0 else "" for i in index]


def encode_batch(
    b: DecisionBatch,
    numbers: Sequence[int],
    fleet_rows: Sequence[int],
    batch_seq: int,
    size: int,
    subset: list[int] | None,
) -> Record:
    """Every row of `b` (the logged rows of a batch of `size` rows, as a batch of their own),
    logged as rows `numbers` of that batch, whose drones are at `fleet_rows` of the fleet;
    `subset`: the whole batch's fleet rows when it covered part of the fleet or another order."""
    m = schemas.DecisionsMsg(stamp_ns=b.now_ns, batch_seq=batch_seq, batch_size=size)
    if subset is not None:
        m.subset_rows.extend(subset)
    m.row.extend(numbers)
    m.fleet_row.extend(fleet_rows)
    m.drone_id.extend(b.drone_ids)
    codes = b.binding.tolist()
    m.binding_code.extend(codes)
    m.binding.extend([_BINDING_LABELS[c] for c in codes])
    m.reason.extend([b.reason(i) for i in range(len(codes))])
    m.cap_mps.extend(b.cap_mps.tolist())
    m.platform_cap_mps.extend(b.platform_cap_mps.tolist())
    m.zone_cap_mps.extend(b.zone_cap_mps.tolist())
    m.force_cap_mps.extend(b.force_cap_mps.tolist())
    m.separation_cap_mps.extend(b.separation_cap_mps.tolist())
    lim = b.limited_velocity_mps.tolist()
    m.limited_velocity_mps.extend(b.limited_velocity_mps.ravel().tolist())
    m.limited_yaw_rate_rps.extend(b.limited_yaw_rate_rps.tolist())
    m.limited_speed_mps.extend([norm3(v) for v in lim])
    m.command_velocity_mps.extend(b.command_velocity_mps.ravel().tolist())
    m.command_stamp_ns.extend(b.command_stamp_ns.tolist())
    m.pose_stamp_ns.extend(b.pose_stamp_ns.tolist())
    person = b.nearest_person.tolist()
    m.nearest_person_id.extend(_names(b.person_ids, person))
    m.nearest_source_id.extend(_names(b.person_sources, person))
    m.nearest_distance_m.extend(b.nearest_distance_m.tolist())
    m.body_region.extend([b.region_ids[r] for r in b.region_index.tolist()])
    m.impact_tilt_deg.extend(b.impact_tilt_deg.tolist())
    m.tilt_deg.extend(b.tilt_deg.tolist())
    m.zone_id.extend(_names(b.zone_ids, b.zone_index.tolist()))
    m.stale_source_id.extend(_names(b.source_ids, b.stale_source.tolist()))
    m.flags.extend(b.flags.tolist())
    m.model_index.extend(b.model_index.tolist())
    return DECISIONS_TOPIC, b.now_ns, "Decisions", m.SerializeToString()


# `Decision` fields that are one column each of `Decisions`, under the same name
_COLUMNS = (
    "drone_id", "row", "cap_mps", "binding", "binding_code", "reason", "platform_cap_mps",
    "zone_cap_mps", "force_cap_mps", "separation_cap_mps", "limited_yaw_rate_rps",
    "limited_speed_mps", "command_stamp_ns", "pose_stamp_ns", "nearest_person_id",
    "nearest_source_id", "nearest_distance_m", "body_region", "impact_tilt_deg", "tilt_deg",
    "zone_id", "stale_source_id", "flags", "model_index", "fleet_row",
)  # fmt: skip


class ColumnsError(ValueError):
    """A `Decisions` record whose columns do not all have one entry per row."""


def rows(m: Any) -> list[Any]:
    """The `Decision` messages (this package's schema) of a decoded `Decisions` record, in row
    order. Raises ColumnsError when a column's length disagrees with the number of rows (a
    record that decodes but was not written by the recorder)."""
    n = len(m.row)
    columns = [list(getattr(m, name)) for name in _COLUMNS]
    lim, cmd = list(m.limited_velocity_mps), list(m.command_velocity_mps)
    for name, column in zip(_COLUMNS, columns, strict=True):
        if len(column) != n:
            raise ColumnsError(f"Decisions column {name} has {len(column)} entries for {n} rows")
    for name, flat in (("limited_velocity_mps", lim), ("command_velocity_mps", cmd)):
        if len(flat) != 3 * n:
            raise ColumnsError(f"Decisions column {name} has {len(flat)} values for {n} rows")
    head = {"stamp_ns": m.stamp_ns, "batch_seq": m.batch_seq, "batch_rows": n,
            "batch_size": m.batch_size}  # fmt: skip
    flags = columns[_COLUMNS.index("flags")]
    out: list[Any] = []
    for k, values in enumerate(zip(*columns, strict=True)):
        d = schemas.DecisionMsg(**head, **dict(zip(_COLUMNS, values, strict=True)))
        d.flag_labels.extend(flag_labels(flags[k]))
        v = d.limited_velocity_mps
        v.x, v.y, v.z = lim[3 * k : 3 * k + 3]
        v = d.command_velocity_mps
        v.x, v.y, v.z = cmd[3 * k : 3 * k + 3]
        if k == 0 and m.subset_rows:
            d.subset_rows.extend(m.subset_rows)
        out.append(d)
    return out
