"""A logged decision against its recomputation: the compared fields, exact, NaN equal to NaN.

`Recomputed` spells a re-decided batch's rows as tuples in `FIELDS` order (built once per
batch from the arrays), so a logged row is checked with one tuple comparison; only a row that
differs is looked at field by field (`decision_diff`). `row_check` is what an audit records per
logged decision, in whichever process re-decided it.
"""

from __future__ import annotations

import math
import operator
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.core.instants import Stacked

# Decision fields compared between the log and the recomputation (exact; NaN equals NaN).
FIELDS = (
    "drone_id",
    "cap_mps",
    "binding_code",
    "flags",
    "platform_cap_mps",
    "zone_cap_mps",
    "force_cap_mps",
    "separation_cap_mps",
    "limited_velocity_mps.x",
    "limited_velocity_mps.y",
    "limited_velocity_mps.z",
    "limited_yaw_rate_rps",
    "command_velocity_mps.x",
    "command_velocity_mps.y",
    "command_velocity_mps.z",
    "command_stamp_ns",
    "pose_stamp_ns",
    "nearest_distance_m",
    "impact_tilt_deg",
    "tilt_deg",
    "model_index",
    "nearest_person_id",
    "nearest_source_id",
    "body_region",
    "zone_id",
    "stale_source_id",
)
LOGGED_FIELDS = operator.attrgetter(*FIELDS)  # a logged Decision's FIELDS as a tuple

Diff = dict[str, tuple[Any, Any]]
# (recomputed cap or None when not recomputed, diff: None not compared, {} identical)
RowCheck = tuple[float | None, Diff | None]


def batch_rows(b: DecisionBatch) -> list[tuple[Any, ...]]:
    """A batch's rows as tuples in `FIELDS` order. A stacked batch (`Stacked.batch`) works as
    well: its person and source indices point into its stacked id lists."""
    near = b.nearest_person.tolist()
    pid = [b.person_ids[p] if p >= 0 else "" for p in near]
    psrc = [b.person_sources[p] if p >= 0 else "" for p in near]
    lim = b.limited_velocity_mps.T.tolist()
    cmd = b.command_velocity_mps.T.tolist()
    return list(
        zip(
            b.drone_ids,
            b.cap_mps.tolist(),
            b.binding.tolist(),
            b.flags.tolist(),
            b.platform_cap_mps.tolist(),
            b.zone_cap_mps.tolist(),
            b.force_cap_mps.tolist(),
            b.separation_cap_mps.tolist(),
            *lim,
            b.limited_yaw_rate_rps.tolist(),
            *cmd,
            b.command_stamp_ns.tolist(),
            b.pose_stamp_ns.tolist(),
            b.nearest_distance_m.tolist(),
            b.impact_tilt_deg.tolist(),
            b.tilt_deg.tolist(),
            b.model_index.tolist(),
            pid,
            psrc,
            [b.region_ids[r] for r in b.region_index.tolist()],
            [b.zone_ids[z] if z >= 0 else "" for z in b.zone_index.tolist()],
            [b.source_ids[x] if x >= 0 else "" for x in b.stale_source.tolist()],
            strict=True,
        )
    )


class Recomputed:
    """A re-decided batch, its rows spelled as tuples in `FIELDS` order (so comparing a logged
    row is one tuple comparison). Rows of instants decided together share one table, built
    once per stack from its arrays: this batch's rows are `table[start:start + n]`."""

    def __init__(self, batch: DecisionBatch | None) -> None:
        """`None`: re-decided later, with other instants (`LogReplay(stack=...)`), and filled
        (`fill_stacked`) before the pass's `on_flushed`."""
        self._batch = batch
        self._stacked: tuple[Stacked, int] | None = None
        self.n = 0 if batch is None else len(batch.drone_ids)
        self.table: list[tuple[Any, ...]] | None = None
        self.start = 0
        self.pending = batch is None

    def fill(self, batch: DecisionBatch) -> None:
        self._batch, self._stacked, self.table, self.start = batch, None, None, 0
        self.n, self.pending = len(batch.drone_ids), False

    def fill_stacked(self, stacked: Stacked, k: int, table: list[tuple[Any, ...]]) -> None:
        """Instant k of `stacked`, whose rows are `table` (`batch_rows(stacked.batch)`)."""
        self._batch, self._stacked, self.table = None, (stacked, k), table
        self.start, self.n = stacked.span(k)
        self.pending = False

    @property
    def batch(self) -> DecisionBatch:
        if self._batch is None:
            if self._stacked is None:
                raise ValueError("not re-decided yet")
            stacked, k = self._stacked
            self._batch = stacked.instant(k)
        return self._batch

    def __len__(self) -> int:
        return self.n

    def row(self, i: int) -> tuple[Any, ...]:
        """Row i (0 <= i < n) as a tuple in `FIELDS` order."""
        if self.table is None:
            self.table, self.start = batch_rows(self.batch), 0
        return self.table[self.start + i]

    def rows(self) -> list[tuple[Any, ...]]:
        if self.table is None:
            self.table, self.start = batch_rows(self.batch), 0
        return self.table[self.start : self.start + self.n]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b)


def decision_diff(logged: Any, rec: Recomputed, i: int, with_reason: bool = False) -> Diff:
    """Fields where the logged decision differs from recomputed row i: name -> (log, new).
    `with_reason` also compares the reason text (replay; the audit compares its inputs)."""
    if i >= rec.n:
        return {"row": (i, rec.n)}
    old, new = LOGGED_FIELDS(logged), rec.row(i)
    out: Diff = {}
    if old != new:  # NaN != NaN: look field by field
        out = {n: (a, b) for n, a, b in zip(FIELDS, old, new, strict=True) if not _same(a, b)}
    if with_reason:
        reason = rec.batch.reason(i)
        if logged.reason != reason:
            out["reason"] = (logged.reason, reason)
    return out


def row_check(logged: Any, values: tuple[Any, ...], rec: Recomputed | None) -> RowCheck:
    """`values`: LOGGED_FIELDS(logged), read once by the caller."""
    if rec is None:
        return None, None
    row = logged.row
    if row < rec.n:
        new = rec.row(row)
        return float(new[1]), ({} if values == new else decision_diff(logged, rec, row))
    return None, decision_diff(logged, rec, row)
