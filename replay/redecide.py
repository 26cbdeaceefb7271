"""Re-deciding one logged batch: the core's per-drone fast path or its vectorized path.

Both are the supervisor core (`supervisor.core.engine`), bit-identical by the core's own
equivalence test (tests/core/test_scalar_equivalence.py); this only chooses the cheaper one
for the audit. `engine.decide`'s cost model is the service's; re-deciding one logged batch
after another, the vectorized call costs more than it assumes (`fleetsafe bench audit`, this
2-core box: ~0.42-0.48 ms per call at 20 and at 100 drones, against its 0.27 ms at two zones)
while the fast path costs what it assumes (~18 us per drone with 3 persons and 2 zones), so
the audit takes the fast path for batches up to ~25 drones rather than ~14.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import (
    SCALAR_ROW_US,
    VECTOR_CALL_US,
    VECTOR_ZONE_US,
    decide_vectorized,
)
from supervisor.core.scalar import decide_scalar
from supervisor.core.state import FleetState, PersonSnapshot

# The vectorized call's measured cost against the core's estimate, replaying a log.
VECTOR_COST_FACTOR = 1.75


def redecide(
    model: CapModel,
    fleet: FleetState,
    persons: PersonSnapshot,
    now_ns: int,
    timeouts: Timeouts,
    rows: npt.ArrayLike | None = None,
) -> DecisionBatch:
    """`engine.decide(model, fleet, persons, now_ns, timeouts, rows)`, same batch, bit for bit."""
    idx = range(len(fleet)) if rows is None else np.asarray(rows, dtype=np.int64).ravel().tolist()
    n, nz = len(idx), len(model.zone_polygons)
    row_us = SCALAR_ROW_US + len(persons.person_ids) + 2 * nz
    if n > 0 and n * row_us <= VECTOR_COST_FACTOR * (VECTOR_CALL_US + VECTOR_ZONE_US * nz):
        batch = decide_scalar(model, fleet, persons, now_ns, timeouts, idx)
        if batch is not None:
            return batch
    return decide_vectorized(model, fleet, persons, now_ns, timeouts, rows)
