"""Golden logs: a log's decisions as recorded, row by row ((drone id, stamp ns) -> the compared
fields, `replay.compare.FIELDS`), and the `identical_to_golden` expectation on them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from replay.compare import FIELDS, LOGGED_FIELDS
from replay.logsession import Core
from replay.recompute import LogReplay, Recomputed, Visitor
from replay.scenarios.expectations import Context, Outcome, make_outcome
from replay.scenarios.model import IdenticalToGolden
from replay.scenarios.series import DecisionSeries
from supervisor.arguments import UsageError


class _Rows(Visitor):
    def __init__(self) -> None:
        self.rows: dict[tuple[str, int], tuple[Any, ...]] = {}

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        self.rows[(logged.drone_id, int(logged.stamp_ns))] = LOGGED_FIELDS(logged)


def read_logged_rows(paths: list[Path]) -> dict[tuple[str, int], tuple[Any, ...]]:
    for p in paths:
        if not p.is_file():
            raise UsageError(f"{p}: no such log")
    v = _Rows()
    LogReplay(paths, redecide=False).run(v)
    return v.rows


def identical_to_golden(s: DecisionSeries, e: IdenticalToGolden, ctx: Context) -> Outcome:
    path = Path(e.golden) if Path(e.golden).is_absolute() else ctx.base / e.golden
    golden = read_logged_rows([path])
    ours = {(r[0], s.t_ns[i].item()): r for i, r in enumerate(s.fields)}
    diffs: list[tuple[int, str, str]] = []
    for key, row in golden.items():
        mine = ours.get(key)
        if mine is None:
            diffs.append((key[1], key[0], "missing from this run"))
        elif mine != row:
            names = [n for n, a, b in zip(FIELDS, row, mine, strict=True) if not _same(a, b)]
            if names:
                diffs.append((key[1], key[0], ", ".join(names)))
    extra = [k for k in ours if k not in golden]
    for key in extra:
        diffs.append((key[1], key[0], "not in the golden log"))
    n = len(diffs)
    if not golden:
        return make_outcome(
            e, "no golden decision", "0 differing rows", False, f"{path}: no decision"
        )
    if n:
        t, drone, what = min(diffs)
        detail = f"first: {drone} at t={(t - s.start_ns) / 1e9:.3f} s: {what}"
        return make_outcome(e, f"{n} differing rows", "0", False, detail)
    return make_outcome(
        e, "0 differing rows", "0", True, f"{len(golden)} rows identical to {path.name}"
    )


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b)
