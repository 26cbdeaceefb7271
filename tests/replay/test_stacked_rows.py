"""What the audit's fast paths rest on: rows read off a stacked batch are the rows of each
instant's own batch, and a reproduced row still has to be within its cap."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from replay.audit.run import AuditOptions, _Auditor
from replay.compare import FIELDS, Recomputed, batch_rows, row_check
from supervisor.core.capmodel import Timeouts
from supervisor.core.instants import decide_stacked
from tests.core.test_instants import _instants
from tests.core.test_scalar_equivalence import MODELS


@pytest.mark.parametrize("policy", sorted(MODELS))
def test_rows_of_a_stacked_batch_are_each_instants_rows(policy: str) -> None:
    rng = np.random.default_rng(sum(map(ord, policy)) + 7)
    persons_seen = stale_seen = 0
    for _ in range(10):
        instants = _instants(rng, policy, int(rng.integers(1, 30)))
        stacked = decide_stacked(MODELS[policy], instants, Timeouts())
        table = batch_rows(stacked.batch)
        for k in range(len(instants)):
            alone = batch_rows(stacked.instant(k))
            r0, n = stacked.span(k)
            assert table[r0 : r0 + n] == alone
            rec = Recomputed(None)
            rec.fill_stacked(stacked, k, table)
            assert rec.rows() == alone and [rec.row(i) for i in range(n)] == alone
            assert batch_rows(rec.batch) == alone  # cut out on demand (replay's reasons)
            persons_seen += sum(r[FIELDS.index("nearest_person_id")] != "" for r in alone)
            stale_seen += sum(r[FIELDS.index("stale_source_id")] != "" for r in alone)
    assert persons_seen and stale_seen  # the id lookups that differ between the layouts ran


def _one_row() -> tuple[Recomputed, tuple[object, ...]]:
    rng = np.random.default_rng(3)
    (inst,) = _instants(rng, sorted(MODELS)[0], 1)
    stacked = decide_stacked(MODELS[sorted(MODELS)[0]], [inst], Timeouts())
    table = batch_rows(stacked.batch)
    rec = Recomputed(None)
    rec.fill_stacked(stacked, 0, table)
    return rec, rec.row(0)


@pytest.mark.parametrize("excess_mps", [0.0, 1e-3, 1.0])
def test_a_reproduced_row_above_its_cap_is_still_a_violation(excess_mps: float) -> None:
    rec, vals = _one_row()
    cap = float(vals[1])  # type: ignore[arg-type]
    logged = SimpleNamespace(row=0, stamp_ns=1, drone_id=vals[0], cap_mps=cap)
    audit = _Auditor(AuditOptions(), None)
    audit.awaiting.append((logged, vals, cap + excess_mps, rec, False))
    audit.on_flushed()
    res = audit.command.result()
    assert res["decisions"] == 1 and res["recomputed_identical"] == 1
    assert res["violations"] == (1 if excess_mps > 0 else 0)
    assert row_check(logged, vals, rec) == (cap, {})
