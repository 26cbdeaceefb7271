"""The supervisor's state as arrays: the fleet (poses, commands) and the detections.

Ingesting an input is a few array writes; deciding reads the arrays. The service and replay
both drive these with the same `Pose`, `VelocityCommand` and `Detections` values, so a
replayed log rebuilds exactly the state the live supervisor had.

Input age is measured from min(stamp_ns, recv_ns): a sender's clock running ahead can never
make an input look fresher than its arrival.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import chain

import numpy as np
import numpy.typing as npt

from supervisor.core.inputs import Detections, Pose, VelocityCommand

NEVER = np.iinfo(np.int64).min // 2  # stamp of an input never received: always stale

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


ROW_ARRAYS = (
    "airframe_index",
    "position_m",
    "orientation_wxyz",
    "velocity_mps",
    "pose_stamp_ns",
    "pose_invalid",
    "cmd_velocity_mps",
    "cmd_yaw_rate_rps",
    "cmd_stamp_ns",
    "cmd_invalid",
)


class FleetState:
    """Per-drone arrays, row i for drone `ids[i]`."""

    def __init__(self, drone_ids: Sequence[str], airframe_index: Sequence[int]) -> None:
        if len(set(drone_ids)) != len(drone_ids):
            raise ValueError("drone ids must be unique")
        n = len(drone_ids)
        self.ids = tuple(drone_ids)
        self.index = {d: i for i, d in enumerate(self.ids)}
        self.airframe_index = np.asarray(airframe_index, dtype=np.int64).reshape(n)
        self.position_m = np.zeros((n, 3))
        self.orientation_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.velocity_mps = np.zeros((n, 3))
        self.pose_stamp_ns = np.full(n, NEVER, dtype=np.int64)
        self.pose_invalid = np.zeros(n, dtype=bool)
        self.cmd_velocity_mps = np.zeros((n, 3))
        self.cmd_yaw_rate_rps = np.zeros(n)
        self.cmd_stamp_ns = np.full(n, NEVER, dtype=np.int64)
        self.cmd_invalid = np.zeros(n, dtype=bool)
        self.invalid_reason: list[str | None] = [None] * n

    def __len__(self) -> int:
        return len(self.ids)

    def take(self, rows: npt.ArrayLike) -> FleetState:
        """A copy holding only `rows` (drone indices), for deciding a subset of the fleet."""
        idx = np.asarray(rows, dtype=np.int64)
        # the per-row lookups over Python ints (`tolist`), not numpy scalars: 250 rows of a
        # 500-drone fleet in 57 µs instead of 81 (every subset `decide` takes its rows here)
        rows_list: list[int] = idx.tolist()
        sub = object.__new__(FleetState)
        ids, reasons = self.ids, self.invalid_reason
        sub.ids = tuple([ids[i] for i in rows_list])
        sub.index = {d: i for i, d in enumerate(sub.ids)}
        for name in ROW_ARRAYS:
            setattr(sub, name, getattr(self, name)[idx])
        sub.invalid_reason = [reasons[i] for i in rows_list]
        return sub

    def copy(self) -> FleetState:
        """Every row copied: `take(range(len(self)))` without the indexing."""
        sub = object.__new__(FleetState)
        sub.ids = self.ids
        sub.index = self.index.copy()
        for name in ROW_ARRAYS:
            setattr(sub, name, getattr(self, name).copy())
        sub.invalid_reason = self.invalid_reason.copy()
        return sub

    # apply_pose and apply_command run per input on the decision thread (~30,000 a second at
    # 500 drones): min(stamp, recv) is spelled out, a builtin call less (~0.15 µs each).
    def apply_pose(self, pose: Pose, recv_ns: int) -> int:
        i = self.index[pose.drone_id]
        self.position_m[i] = pose.position_m
        self.orientation_wxyz[i] = pose.orientation_wxyz
        self.velocity_mps[i] = pose.velocity_mps
        stamp_ns = pose.stamp_ns
        self.pose_stamp_ns[i] = stamp_ns if stamp_ns < recv_ns else recv_ns
        self.pose_invalid[i] = False
        if not self.cmd_invalid[i]:
            self.invalid_reason[i] = None
        return i

    def apply_command(self, cmd: VelocityCommand, recv_ns: int) -> int:
        i = self.index[cmd.drone_id]
        self.cmd_velocity_mps[i] = cmd.velocity_mps
        self.cmd_yaw_rate_rps[i] = cmd.yaw_rate_rps
        stamp_ns = cmd.stamp_ns
        self.cmd_stamp_ns[i] = stamp_ns if stamp_ns < recv_ns else recv_ns
        self.cmd_invalid[i] = False
        if not self.pose_invalid[i]:
            self.invalid_reason[i] = None
        return i

    def apply_poses(
        self,
        rows: I64,
        position_m: F64,
        orientation_wxyz: F64,
        velocity_mps: F64,
        stamp_ns: int,
        recv_ns: int,
    ) -> None:
        """Valid poses of the drones at fleet `rows` (one array row each), all stamped
        `stamp_ns` and received at `recv_ns`: what `apply_pose` does for each, as a few array
        writes. For a simulator that holds its fleet as arrays (replay/scenarios/simulate.py:
        building and applying a `Pose` per drone was ~1/7 of `fleetsafe bench scenario`)."""
        self.position_m[rows] = position_m
        self.orientation_wxyz[rows] = orientation_wxyz
        self.velocity_mps[rows] = velocity_mps
        self.pose_stamp_ns[rows] = min(stamp_ns, recv_ns)
        self.pose_invalid[rows] = False
        self._clear_reasons(rows, self.cmd_invalid)

    def apply_commands(self, rows: I64, velocity_mps: F64, stamp_ns: int, recv_ns: int) -> None:
        """Valid commands (no yaw rate) of the drones at fleet `rows`, all stamped `stamp_ns`
        and received at `recv_ns`: what `apply_command` does for each, as array writes."""
        self._write_commands(rows, velocity_mps, 0.0, min(stamp_ns, recv_ns))

    def apply_command_rows(
        self,
        rows: Sequence[int],
        velocity_mps: Sequence[Sequence[float]],
        yaw_rate_rps: Sequence[float],
        stamp_ns: Sequence[int],
    ) -> None:
        """Valid commands of the drones at fleet `rows` (distinct), each with its own values
        and `stamp_ns` already min(stamp, recv): what `apply_command` does for each, as one
        array write per field. For the service's ingest, which applies an iteration's
        commands at once (`Ingest`: at 300 commands ~1.4 -> ~0.4 µs per command)."""
        n = len(rows)
        if len(set(rows)) != n:
            raise ValueError("apply_command_rows: a drone's row appears twice")
        self._write_commands(
            np.fromiter(rows, np.int64, n),
            np.fromiter(chain.from_iterable(velocity_mps), np.float64, 3 * n).reshape(n, 3),
            np.fromiter(yaw_rate_rps, np.float64, n),
            np.fromiter(stamp_ns, np.int64, n),
        )

    def _write_commands(
        self, rows: I64, velocity_mps: F64, yaw_rate_rps: F64 | float, stamp_ns: I64 | int
    ) -> None:
        """Valid commands' fields and validity at fleet `rows`: the one array form of what
        `apply_command` does (stamps already min(stamp, recv))."""
        self.cmd_velocity_mps[rows] = velocity_mps
        self.cmd_yaw_rate_rps[rows] = yaw_rate_rps
        self.cmd_stamp_ns[rows] = stamp_ns
        self.cmd_invalid[rows] = False
        self._clear_reasons(rows, self.pose_invalid)

    def _clear_reasons(self, rows: I64, other_invalid: npt.NDArray[np.bool_]) -> None:
        reasons = self.invalid_reason
        if reasons.count(None) == len(reasons):
            return  # nothing to clear
        for i in rows[~other_invalid[rows]].tolist():
            reasons[i] = None

    def reject_pose(self, drone_id: str, reason: str) -> int:
        """A malformed pose: the drone is treated as stale (hover) until a valid one arrives."""
        i = self.index[drone_id]
        self.pose_invalid[i] = True
        self.invalid_reason[i] = f"pose rejected: {reason}"
        return i

    def reject_command(self, drone_id: str, reason: str) -> int:
        i = self.index[drone_id]
        self.cmd_invalid[i] = True
        self.invalid_reason[i] = f"command rejected: {reason}"
        return i


@dataclass(frozen=True)
class Source:
    id: str
    timeout_ns: int
    coverage_xy_m: tuple[tuple[float, float], ...] | None = None  # None: the whole facility
    required: bool = True  # configured sources must report; unknown ones only add persons


@dataclass(frozen=True)
class PersonSnapshot:
    """The fused person set at one instant, from every fresh source."""

    position_m: F64  # (M, 3)
    sigma_m: F64  # (M,) position uncertainty, reduces distance
    height_m: F64  # (M,) NaN when unknown
    speed_bound_mps: F64  # (M,) |velocity| when reported, NaN otherwise
    age_ns: I64  # (M,) age of the frame the person came from
    person_ids: tuple[str, ...]
    person_source_ids: tuple[str, ...]  # the source of each person
    source_ids: tuple[str, ...]
    source_stale: npt.NDArray[np.bool_]  # (S,) required sources past timeout or invalid
    source_required: npt.NDArray[np.bool_]  # (S,)
    source_coverage: tuple[F64 | None, ...]  # (S,) polygons


@dataclass(frozen=True)
class _FrameArrays:
    """One frame's persons as arrays, built once when the frame arrives."""

    position_m: F64
    sigma_m: F64
    height_m: F64
    speed_bound_mps: F64
    person_ids: tuple[str, ...]

    @staticmethod
    def of(frame: Detections) -> _FrameArrays:
        ps = frame.persons
        vel = [(np.nan,) * 3 if p.velocity_mps is None else p.velocity_mps for p in ps]
        v = np.array(vel, dtype=np.float64).reshape(-1, 3)
        return _FrameArrays(
            position_m=np.array([p.position_m for p in ps], dtype=np.float64).reshape(-1, 3),
            sigma_m=np.array([p.position_sigma_m for p in ps], dtype=np.float64),
            height_m=np.array(
                [np.nan if p.height_m is None else p.height_m for p in ps], dtype=np.float64
            ),
            speed_bound_mps=np.sqrt(np.einsum("ij,ij->i", v, v)),
            person_ids=tuple(p.id for p in ps),
        )


class DetectionState:
    """Latest frame per source; a source's frame is its whole view, replacing the last one."""

    def __init__(self, sources: Sequence[Source], default_timeout_ns: int = 500_000_000) -> None:
        self.sources: list[Source] = []
        self.index: dict[str, int] = {}
        self.default_timeout_ns = default_timeout_ns
        self.stamp_ns: list[int] = []
        self.invalid: list[bool] = []
        self._arrays: list[_FrameArrays | None] = []
        self._coverage: list[F64 | None] = []
        self._version = 0  # bumped by every change the fused person arrays depend on
        self._fused: tuple[tuple[int, tuple[int, ...]], _Fused] | None = None
        for src in sources:
            self._add(src)

    def _add(self, src: Source) -> int:
        if src.id in self.index:
            raise ValueError(f"detection source {src.id!r} is listed twice")
        i = len(self.sources)
        self.sources.append(src)
        self.index[src.id] = i
        self.stamp_ns.append(int(NEVER))
        self.invalid.append(False)
        self._arrays.append(None)
        cov = src.coverage_xy_m
        self._coverage.append(None if cov is None else np.array(cov, dtype=np.float64))
        self._version += 1
        return i

    def _source(self, source_id: str) -> int:
        i = self.index.get(source_id)
        if i is None:  # an unconfigured source: its persons count, its silence does not
            i = self._add(Source(source_id, self.default_timeout_ns, None, required=False))
        return i

    def apply(self, frame: Detections, recv_ns: int) -> int:
        i = self._source(frame.source_id)
        self._arrays[i] = _FrameArrays.of(frame)
        self.stamp_ns[i] = min(frame.stamp_ns, recv_ns)
        self.invalid[i] = False
        self._version += 1
        return i

    def reject(self, source_id: str) -> int:
        """A malformed frame: the source counts as stale until its next valid frame."""
        i = self._source(source_id)
        self.invalid[i] = True
        self._version += 1
        return i

    def snapshot(self, now_ns: int) -> PersonSnapshot:
        stale = np.zeros(len(self.sources), dtype=bool)
        fresh_ages: list[tuple[int, int]] = []  # (source, frame age) of fresh sources with persons
        for i, s in enumerate(self.sources):
            frame_age = now_ns - self.stamp_ns[i]
            arrays = self._arrays[i]
            fresh = arrays is not None and not self.invalid[i] and frame_age <= s.timeout_ns
            stale[i] = s.required and not fresh
            if fresh and arrays is not None and arrays.person_ids:
                fresh_ages.append((i, max(0, frame_age)))
        # The fused arrays only change when a frame arrives or a source turns fresh or stale:
        # reuse them while neither happened (the ages are recomputed every time).
        key = (self._version, tuple(i for i, _ in fresh_ages))
        if self._fused is None or self._fused[0] != key:
            self._fused = (key, self._fuse([i for i, _ in fresh_ages]))
        f = self._fused[1]
        age = np.repeat(np.array([g for _, g in fresh_ages], dtype=np.int64), f.counts)
        return PersonSnapshot(
            position_m=f.position_m,
            sigma_m=f.sigma_m,
            height_m=f.height_m,
            speed_bound_mps=f.speed_bound_mps,
            age_ns=age,
            person_ids=f.person_ids,
            person_source_ids=f.person_source_ids,
            source_ids=f.source_ids,
            source_stale=stale,
            source_required=f.source_required,
            source_coverage=f.source_coverage,
        )

    def _fuse(self, fresh: list[int]) -> _Fused:
        parts = [a for a in (self._arrays[i] for i in fresh) if a is not None]
        counts = [len(a.person_ids) for a in parts]
        if parts:
            position = np.concatenate([a.position_m for a in parts])
            sigma = np.concatenate([a.sigma_m for a in parts])
            height = np.concatenate([a.height_m for a in parts])
            speed = np.concatenate([a.speed_bound_mps for a in parts])
            src = np.repeat(np.array(fresh, dtype=np.int64), counts)
            pids = tuple(pid for a in parts for pid in a.person_ids)
        else:
            position = np.zeros((0, 3))
            sigma = height = speed = np.zeros(0)
            src = np.zeros(0, dtype=np.int64)
            pids = ()
        for arr in (position, sigma, height, speed, src):
            arr.flags.writeable = False  # shared by every snapshot until the next change
        return _Fused(
            position_m=position,
            sigma_m=sigma,
            height_m=height,
            speed_bound_mps=speed,
            counts=counts,
            person_ids=pids,
            person_source_ids=tuple(self.sources[int(i)].id for i in src),
            source_ids=tuple(s.id for s in self.sources),
            source_required=np.array([s.required for s in self.sources], dtype=bool),
            source_coverage=tuple(self._coverage),
        )


@dataclass(frozen=True)
class _Fused:
    """The fresh sources' persons concatenated, as `DetectionState.snapshot` shares them."""

    position_m: F64
    sigma_m: F64
    height_m: F64
    speed_bound_mps: F64
    counts: list[int]
    person_ids: tuple[str, ...]
    person_source_ids: tuple[str, ...]
    source_ids: tuple[str, ...]
    source_required: npt.NDArray[np.bool_]
    source_coverage: tuple[F64 | None, ...]
