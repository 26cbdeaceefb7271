"""The caps message body from a `DecisionBatch` row, built straight from the arrays.

Same members and values as `Decision.to_dict()` (a test holds them equal), with JSON's missing
infinity written as null, plus `supervisor_id` and `seq`; about 5× cheaper than spelling the
row out, which matters at thousands of caps per second. With the batch's `lists()` (the
outputs pass theirs) the values every limited command reads too come from Python lists rather
than numpy scalars: a caps message (body, reason, JSON) went from ~20 to ~15 µs in the fleet of
`fleetsafe bench loop` (500 drones, 100 commands per iteration).
"""

from __future__ import annotations

import math
from typing import Any

from supervisor.core.decision import DecisionBatch, RowLists
from supervisor.core.reasons import Binding, flag_labels

_LABELS = {int(b): b.label for b in Binding}


def _f(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def caps_body(
    batch: DecisionBatch,
    k: int,
    supervisor_id: str,
    seq: int,
    lists: RowLists | None = None,
    reason: str | None = None,
) -> dict[str, Any]:
    """Row `k`'s caps message body; `lists`: the batch's `lists()`, if the caller has them;
    `reason`: `batch.reason(k)`, if the caller has it already."""
    c: Any = batch if lists is None else lists
    p = int(c.nearest_person[k])
    z = int(c.zone_index[k])
    s = int(c.stale_source[k])
    return {
        "drone_id": batch.drone_ids[k],
        "supervisor_id": supervisor_id,
        "seq": seq,
        "stamp_ns": batch.now_ns,
        "cap_mps": float(c.cap_mps[k]),
        "binding": _LABELS[int(c.binding[k])],
        "reason": batch.reason(k, lists) if reason is None else reason,
        "caps_mps": {
            "platform": _f(batch.platform_cap_mps[k]),
            "zone": _f(batch.zone_cap_mps[k]),
            "force": _f(batch.force_cap_mps[k]),
            "separation": _f(batch.separation_cap_mps[k]),
        },
        "nearest_person": None
        if p < 0
        else {
            "source": batch.person_sources[p],
            "id": batch.person_ids[p],
            "distance_m": _f(c.nearest_distance_m[k]),
        },
        "body_region": batch.region_ids[int(c.region_index[k])],
        "impact_tilt_deg": _f(c.impact_tilt_deg[k]),
        "tilt_deg": _f(batch.tilt_deg[k]),
        "zone": batch.zone_ids[z] if z >= 0 else None,
        "stale_source": batch.source_ids[s] if s >= 0 else None,
        "flags": list(flag_labels(int(batch.flags[k]))),
        "stop": batch.stop_of(k, lists),
        "separation_model": batch.separation_of(k),
        "closing": _closing(batch, k, lists),
    }


def _closing(batch: DecisionBatch, k: int, lists: RowLists | None) -> dict[str, Any] | None:
    p, cap = batch.closing_of(k, lists)
    if p < 0:
        return None
    return {"source": batch.person_sources[p], "id": batch.person_ids[p], "cap_mps": _f(cap)}
