"""The caps message body from a `DecisionBatch` row, built straight from the arrays.

Same members and values as `Decision.to_dict()` (a test holds them equal), with JSON's missing
infinity written as null, plus `supervisor_id` and `seq`; about 5× cheaper than spelling the
row out, which matters at thousands of caps per second.
"""

from __future__ import annotations

import math
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding, flag_labels

_LABELS = {int(b): b.label for b in Binding}


def _f(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def caps_body(batch: DecisionBatch, k: int, supervisor_id: str, seq: int) -> dict[str, Any]:
    p = int(batch.nearest_person[k])
    z = int(batch.zone_index[k])
    s = int(batch.stale_source[k])
    return {
        "drone_id": batch.drone_ids[k],
        "supervisor_id": supervisor_id,
        "seq": seq,
        "stamp_ns": batch.now_ns,
        "cap_mps": float(batch.cap_mps[k]),
        "binding": _LABELS[int(batch.binding[k])],
        "reason": batch.reason(k),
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
            "distance_m": _f(batch.nearest_distance_m[k]),
        },
        "body_region": batch.region_ids[int(batch.region_index[k])],
        "impact_tilt_deg": _f(batch.impact_tilt_deg[k]),
        "tilt_deg": _f(batch.tilt_deg[k]),
        "zone": batch.zone_ids[z] if z >= 0 else None,
        "stale_source": batch.source_ids[s] if s >= 0 else None,
        "flags": list(flag_labels(int(batch.flags[k]))),
        "separation_model": batch.separation_of(k),
        "closing": _closing(batch, k),
    }


def _closing(batch: DecisionBatch, k: int) -> dict[str, Any] | None:
    p, cap = batch.closing_of(k)
    if p < 0:
        return None
    return {"source": batch.person_sources[p], "id": batch.person_ids[p], "cap_mps": _f(cap)}
