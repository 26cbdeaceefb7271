"""Deciding many instants in one vectorized call: what replaying a log needs.

A log holds one decision batch per instant (every command, every watchdog tick), each decided
against the state of its own moment. `decide_instants` stacks many such instants — each a
copy of the rows it decided (`FleetState.take`), its person snapshot and its `now_ns` — into
one `decide_vectorized` call, where every row decides at its own time against its own
instant's persons and sources only (`Groups`), and splits the result back into one
`DecisionBatch` per instant, the same bit for bit as deciding each alone
(tests/core/test_instants.py). The vectorized core's ~0.2-0.4 ms per call is then paid once
per stack instead of once per instant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide_vectorized, persons_finite
from supervisor.core.groups import Groups
from supervisor.core.state import ROW_ARRAYS, FleetState, PersonSnapshot

_ROW_FIELDS = tuple(
    f.name
    for f in dataclasses.fields(DecisionBatch)
    if f.name
    not in {
        "now_ns", "drone_ids", "nearest_person", "stale_source", "person_ids",
        "person_sources", "source_ids", "region_ids", "zone_ids", "invalid_reason",
        "stop_index", "stop_labels",  # operator stops are laid over a batch after deciding it
        "separation_model", "closing_person", "closing_cap_mps",
    }
)  # fmt: skip


@dataclass(frozen=True)
class Instant:
    fleet: FleetState  # the rows decided at this instant, as copied then
    persons: PersonSnapshot
    now_ns: int


def _stack_fleet(instants: Sequence[Instant]) -> FleetState:
    fleet = object.__new__(FleetState)  # ids repeat across instants: no index by id
    fleet.ids = tuple(d for inst in instants for d in inst.fleet.ids)
    fleet.index = {}
    for name in ROW_ARRAYS:
        setattr(fleet, name, np.concatenate([getattr(i.fleet, name) for i in instants]))
    fleet.invalid_reason = [r for inst in instants for r in inst.fleet.invalid_reason]
    return fleet


def _stack_persons(instants: Sequence[Instant]) -> PersonSnapshot:
    ps = [i.persons for i in instants]
    return PersonSnapshot(
        position_m=np.concatenate([p.position_m for p in ps]),
        sigma_m=np.concatenate([p.sigma_m for p in ps]),
        height_m=np.concatenate([p.height_m for p in ps]),
        speed_bound_mps=np.concatenate([p.speed_bound_mps for p in ps]),
        age_ns=np.concatenate([p.age_ns for p in ps]),
        person_ids=tuple(x for p in ps for x in p.person_ids),
        person_source_ids=tuple(x for p in ps for x in p.person_source_ids),
        source_ids=tuple(x for p in ps for x in p.source_ids),
        source_stale=np.concatenate([p.source_stale for p in ps]),
        source_required=np.concatenate([p.source_required for p in ps]),
        source_coverage=tuple(c for p in ps for c in p.source_coverage),
    )


@dataclass(frozen=True)
class Stacked:
    """Every instant's rows decided in one batch. Persons and sources are stacked too, so
    `batch.nearest_person` and `batch.stale_source` index the stacked `person_ids` and
    `source_ids` directly; `instant(k)` cuts out instant k's own `DecisionBatch`."""

    batch: DecisionBatch
    instants: Sequence[Instant]
    starts: tuple[tuple[int, int, int], ...]  # per instant: its first row, person, source

    def __len__(self) -> int:
        return len(self.instants)

    def span(self, k: int) -> tuple[int, int]:
        """(first row, number of rows) of instant k in `batch`."""
        return self.starts[k][0], len(self.instants[k].fleet)

    def instant(self, k: int) -> DecisionBatch:
        """Instant k's batch, as deciding it alone returns it."""
        big, inst = self.batch, self.instants[k]
        r0, p0, s0 = self.starts[k]
        rows = slice(r0, r0 + len(inst.fleet))
        near, stale = big.nearest_person[rows], big.stale_source[rows]
        return DecisionBatch(
            now_ns=int(inst.now_ns),
            drone_ids=big.drone_ids[rows],
            nearest_person=np.where(near >= 0, near - p0, -1),
            stale_source=np.where(stale >= 0, stale - s0, -1),
            person_ids=inst.persons.person_ids,
            person_sources=inst.persons.person_source_ids,
            source_ids=inst.persons.source_ids,
            region_ids=big.region_ids,
            zone_ids=big.zone_ids,
            invalid_reason=big.invalid_reason[rows],
            separation_model=big.separation_model
            if isinstance(big.separation_model, str)
            else big.separation_model[rows],
            closing_person=None
            if big.closing_person is None
            else np.where(big.closing_person[rows] >= 0, big.closing_person[rows] - p0, -1),
            closing_cap_mps=None if big.closing_cap_mps is None else big.closing_cap_mps[rows],
            **{name: getattr(big, name)[rows] for name in _ROW_FIELDS},
        )


def decide_stacked(model: CapModel, instants: Sequence[Instant], timeouts: Timeouts) -> Stacked:
    """Every instant decided in one vectorized call, its rows at its own `now_ns` against its
    own persons and sources only."""
    if not instants:
        raise ValueError("nothing to decide")
    if any(len(i.fleet) == 0 for i in instants):
        raise ValueError("every instant needs at least one row to decide")
    n_rows = [len(i.fleet) for i in instants]
    n_persons = [len(i.persons.person_ids) for i in instants]
    n_sources = [len(i.persons.source_ids) for i in instants]
    per_instant = np.arange(len(instants))
    groups = Groups(
        now_ns=np.repeat(np.array([i.now_ns for i in instants], dtype=np.int64), n_rows),
        row_group=np.repeat(per_instant, n_rows),
        person_group=np.repeat(per_instant, n_persons),
        source_group=np.repeat(per_instant, n_sources),
        persons_ok=np.repeat([persons_finite(i.persons) for i in instants], n_rows),
        no_sources=np.repeat([not i.persons.source_required.any() for i in instants], n_rows),
        has_persons=np.repeat(np.array(n_persons) > 0, n_rows),
    )
    fleet = _stack_fleet(instants)
    big = decide_vectorized(model, fleet, _stack_persons(instants), 0, timeouts, groups=groups)
    starts = []
    r0 = p0 = s0 = 0
    for n, m, k in zip(n_rows, n_persons, n_sources, strict=True):
        starts.append((r0, p0, s0))
        r0, p0, s0 = r0 + n, p0 + m, s0 + k
    return Stacked(big, instants, tuple(starts))


def decide_instants(
    model: CapModel, instants: Sequence[Instant], timeouts: Timeouts
) -> list[DecisionBatch]:
    """One batch per instant, as `decide_vectorized(model, i.fleet, i.persons, i.now_ns,
    timeouts)` would return it, from one vectorized call."""
    if not instants:
        return []
    stacked = decide_stacked(model, instants, timeouts)
    return [stacked.instant(k) for k in range(len(instants))]
