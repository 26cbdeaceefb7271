"""`DecisionSeries`: every decision of a scenario run, as columns, for the expectations.

Built from decided batches (a generated run, or a log re-decided) or from logged `Decision`
records (a log judged as recorded), one row per drone per instant, in decision order. Each row
also holds the drone's position at that instant (its state when decided), and the series
keeps, per detection source, the stamp of its freshest frame at every instant, so the
expectations need nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from replay.compare import FIELDS, LOGGED_FIELDS, batch_rows
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding
from supervisor.core.state import NEVER, Source

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
MAX_STEP_S = 0.2  # a row stands for at most this long (a longer silence is a gap, not flight)
_COLUMNS = (
    "t_ns",
    "drone",
    "airframe",
    "cap_mps",
    "binding",
    "force_cap_mps",
    "limited_mps",
    "command_mps",
    "pose_stamp_ns",
    "nearest_distance_m",
    "model_index",
    "region_index",
    "zone_index",
    "stale_index",
)
_FIELD_AT = {name: k for k, name in enumerate(FIELDS)}
_HOVERING = np.array([int(b) for b in Binding if b.hovers], dtype=np.int64)  # zero output


@dataclass
class DecisionSeries:
    model: CapModel
    timeouts: Timeouts
    sources: tuple[Source, ...]
    drone_ids: tuple[str, ...] = ()
    start_ns: int = 0
    watchdog_hz: float = 50.0
    # per row
    t_ns: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    drone: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    airframe: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    cap_mps: F64 = field(default_factory=lambda: np.zeros(0))
    binding: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    force_cap_mps: F64 = field(default_factory=lambda: np.zeros(0))
    limited_mps: F64 = field(default_factory=lambda: np.zeros(0))
    command_mps: F64 = field(default_factory=lambda: np.zeros(0))
    pose_stamp_ns: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    nearest_distance_m: F64 = field(default_factory=lambda: np.zeros(0))
    model_index: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    position_m: F64 = field(default_factory=lambda: np.zeros((0, 3)))
    region_index: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    zone_index: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # -1: none
    stale_index: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # -1: none
    source_names: list[str] = field(default_factory=list)  # what stale_index points into
    # the batches (or logged reasons) rows came from, for spelling out a row's reason
    _reasons: list[tuple[int, Any]] = field(default_factory=list)  # (first row, batch | str)
    # per instant: its time, and each source's freshest frame stamp then (NEVER: none yet)
    instant_ns: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    source_fresh_ns: dict[str, I64] = field(default_factory=dict)
    fields: list[tuple[Any, ...]] = field(default_factory=list)  # FIELDS tuples, per row

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def hover(self) -> npt.NDArray[np.bool_]:
        return np.isin(self.binding, _HOVERING)

    def time_s(self, i: int) -> float:
        return (int(self.t_ns[i]) - self.start_ns) / 1e9

    def step_s(self) -> F64:
        """How long each row stands for: to the drone's next decision, at most MAX_STEP_S
        (the last row of a drone: its previous step)."""
        out = np.zeros(len(self))
        for d in range(len(self.drone_ids)):
            idx = np.flatnonzero(self.drone == d)
            if len(idx) == 0:
                continue
            dt = np.diff(self.t_ns[idx]) / 1e9
            last = dt[-1] if len(dt) else 0.0
            out[idx] = np.minimum(np.append(dt, last), MAX_STEP_S)
        return out

    def region(self, i: int) -> str:
        return self.model.region_ids[int(self.region_index[i])]

    def zone(self, i: int) -> str:
        z = int(self.zone_index[i])
        return self.model.zone_ids[z] if z >= 0 else ""

    def stale_source(self, i: int) -> str:
        x = int(self.stale_index[i])
        return self.source_names[x] if x >= 0 else ""

    def reason(self, i: int) -> str:
        """Row i's reason, as the core words it."""
        starts = [a for a, _ in self._reasons]
        k = int(np.searchsorted(starts, i, side="right")) - 1
        first, src = self._reasons[k]
        return src if isinstance(src, str) else str(src.reason(i - first))

    def row_text(self, i: int) -> str:
        return f"{self.drone_ids[int(self.drone[i])]} at t={self.time_s(i):.3f} s"


@dataclass(frozen=True)
class DroneSeries:
    """One drone's decisions in time order: for asserting on the decision series in code."""

    drone_id: str
    t_s: F64  # since the scenario's start
    cap_mps: F64
    output_mps: F64  # |limited velocity|
    command_mps: F64
    force_cap_mps: F64
    binding: tuple[str, ...]  # labels: platform, zone, force, separation, pose_stale, ...
    position_m: F64  # (n, 3), as the supervisor knew it

    def at(self, t_s: float) -> int:
        """The index of the last decision at or before `t_s`."""
        return max(0, int(np.searchsorted(self.t_s, t_s, side="right")) - 1)


def drone_series(s: DecisionSeries, drone_id: str) -> DroneSeries:
    if drone_id not in s.drone_ids:
        raise KeyError(f"no drone {drone_id!r}; drones: {list(s.drone_ids)}")
    idx = np.flatnonzero(s.drone == s.drone_ids.index(drone_id))
    return DroneSeries(
        drone_id,
        (s.t_ns[idx] - s.start_ns) / 1e9,
        s.cap_mps[idx],
        s.limited_mps[idx],
        s.command_mps[idx],
        s.force_cap_mps[idx],
        tuple(Binding(int(b)).label for b in s.binding[idx]),
        s.position_m[idx],
    )


class SeriesBuilder:
    """Collects rows; `finish()` makes the columns."""

    def __init__(
        self,
        model: CapModel,
        timeouts: Timeouts,
        sources: tuple[Source, ...],
        drone_ids: tuple[str, ...],
        start_ns: int,
        watchdog_hz: float,
        keep_fields: bool = False,
    ) -> None:
        self.series = DecisionSeries(model, timeouts, sources, drone_ids, start_ns, watchdog_hz)
        self.keep_fields = keep_fields
        self._index = {d: i for i, d in enumerate(drone_ids)}
        self._cols: dict[str, list[Any]] = {c: [] for c in _COLUMNS}
        self._pos: list[F64] = []
        self._instants: list[int] = []
        self._fresh: dict[str, list[int]] = {s.id: [] for s in sources}
        self._rows = 0
        self._tables: dict[tuple[str, ...], I64] = {}
        self._drones: dict[tuple[str, ...], I64] = {}

    def _source_name(self, source_id: str) -> int:
        names = self.series.source_names
        if source_id not in names:
            names.append(source_id)
        return names.index(source_id)

    def _drone(self, drone_id: str) -> int:
        i = self._index.get(drone_id)
        if i is None:  # a drone of a later session (another supervisor's log)
            i = self._index[drone_id] = len(self._index)
        return i

    def add_source(self, source: Source) -> None:
        """A source first met in a later session: NEVER fresh before it."""
        if source.id not in self._fresh:
            self._fresh[source.id] = [int(NEVER)] * len(self._instants)
            self.series.sources = (*self.series.sources, source)

    def instant(self, now_ns: int, fresh_ns: dict[str, int]) -> None:
        """A decision instant, with each source's freshest frame stamp (`NEVER` if none)."""
        self._instants.append(now_ns)
        for sid, col in self._fresh.items():
            col.append(fresh_ns.get(sid, int(NEVER)))

    def add_batch(
        self, batch: DecisionBatch, airframe: npt.ArrayLike, position_m: npt.ArrayLike
    ) -> None:
        """A decided batch; `airframe` and `position_m` per row (the state it was decided on)."""
        n = len(batch)
        c = self._cols
        c["t_ns"].append(np.full(n, batch.now_ns, dtype=np.int64))
        drones = self._drones.get(batch.drone_ids)  # a drone's index never changes once given
        if drones is None:
            drones = self._drones[batch.drone_ids] = np.array(
                [self._drone(d) for d in batch.drone_ids], dtype=np.int64
            )
        c["drone"].append(drones)
        c["airframe"].append(np.array(airframe, dtype=np.int64))
        c["cap_mps"].append(batch.cap_mps)
        c["binding"].append(batch.binding)
        c["force_cap_mps"].append(batch.force_cap_mps)
        # np.linalg.norm(v, axis=1)'s own arithmetic, without its ~9 us of argument handling
        lv, cv = batch.limited_velocity_mps, batch.command_velocity_mps
        c["limited_mps"].append(np.sqrt(np.add.reduce(lv * lv, axis=1)))
        c["command_mps"].append(np.sqrt(np.add.reduce(cv * cv, axis=1)))
        c["pose_stamp_ns"].append(batch.pose_stamp_ns)
        c["nearest_distance_m"].append(batch.nearest_distance_m)
        c["model_index"].append(batch.model_index)
        # a copy: the fleet's arrays are the live state, written again at the next instant
        self._pos.append(np.array(position_m, dtype=np.float64).reshape(n, 3))
        c["region_index"].append(batch.region_index)
        c["zone_index"].append(batch.zone_index)
        table = self._tables.get(batch.source_ids)
        if table is None:
            table = self._tables[batch.source_ids] = np.array(
                [self._source_name(x) for x in batch.source_ids] + [-1], dtype=np.int64
            )
        c["stale_index"].append(table[batch.stale_source])  # -1 indexes the appended -1
        s = self.series
        s._reasons.append((self._rows, batch))
        self._rows += n
        if self.keep_fields:
            s.fields.extend(batch_rows(batch))

    def add_logged(self, d: Any, airframe: int, position_m: npt.ArrayLike) -> None:
        """One logged `Decision` record, judged as recorded."""
        c = self._cols
        lv, cv = d.limited_velocity_mps, d.command_velocity_mps
        c["t_ns"].append(np.array([d.stamp_ns], dtype=np.int64))
        c["drone"].append(np.array([self._drone(d.drone_id)], dtype=np.int64))
        c["airframe"].append(np.array([airframe], dtype=np.int64))
        c["cap_mps"].append(np.array([d.cap_mps]))
        c["binding"].append(np.array([d.binding_code], dtype=np.int64))
        c["force_cap_mps"].append(np.array([d.force_cap_mps]))
        c["limited_mps"].append(np.array([float(np.sqrt(lv.x**2 + lv.y**2 + lv.z**2))]))
        c["command_mps"].append(np.array([float(np.sqrt(cv.x**2 + cv.y**2 + cv.z**2))]))
        c["pose_stamp_ns"].append(np.array([d.pose_stamp_ns], dtype=np.int64))
        c["nearest_distance_m"].append(np.array([d.nearest_distance_m]))
        c["model_index"].append(np.array([d.model_index], dtype=np.int64))
        self._pos.append(np.asarray(position_m, dtype=np.float64).reshape(1, 3))
        s = self.series
        c["region_index"].append(np.array([s.model.regions.index(d.body_region)]))
        zone = s.model.zone_ids.index(d.zone_id) if d.zone_id in s.model.zone_ids else -1
        c["zone_index"].append(np.array([zone], dtype=np.int64))
        stale = self._source_name(d.stale_source_id) if d.stale_source_id else -1
        c["stale_index"].append(np.array([stale], dtype=np.int64))
        s._reasons.append((self._rows, str(d.reason)))
        self._rows += 1
        if self.keep_fields:
            s.fields.append(LOGGED_FIELDS(d))

    def finish(self) -> DecisionSeries:
        s = self.series
        s.drone_ids = tuple(self._index)
        for name, parts in self._cols.items():
            ints = ("t_ns", "drone", "airframe", "binding", "region_index", "zone_index")
            dtype = np.int64 if name in (*ints, "stale_index") else None
            if parts:
                setattr(s, name, np.concatenate(parts).astype(dtype or parts[0].dtype))
        if self._pos:
            s.position_m = np.concatenate(self._pos)
        s.instant_ns = np.array(self._instants, dtype=np.int64)
        s.source_fresh_ns = {k: np.array(v, dtype=np.int64) for k, v in self._fresh.items()}
        return s


def field_value(row: tuple[Any, ...], name: str) -> Any:
    return row[_FIELD_AT[name]]
