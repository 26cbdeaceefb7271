"""Active operator stops laid over a decision batch: `binding = stop`, naming the stop.

A stop is the most restrictive rule there is, so it applies after every cap of `engine.decide`
(both its paths) and over them: a held drone's cap is 0 and its limited command zero; a landing
drone's cap is the land speed and its command straight down at that speed until it is at the
floor. Which stops cover which drone is `stops.latch` (zone membership from the drone's
position; an unknown position counts as inside every stopped zone). The winning stop (most
restrictive, then oldest) is named by `DecisionBatch.stop_index` into `stop_labels`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from supervisor.core.decision import DecisionBatch
from supervisor.core.geometry import points_in_polygon
from supervisor.core.reasons import (
    B_INPUT_NONFINITE,
    B_POSE_INVALID,
    B_POSE_STALE,
    B_STOP,
    B_STOP_LAND,
)
from supervisor.stops.latch import DRONE, FLEET, LAND, LAND_SPEED_MPS, TOUCHDOWN_M, Stop

F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]


def covered(stop: Stop, drone_ids: tuple[str, ...], position_m: F64, known: Bool) -> Bool:
    """Which rows `stop` covers (the vectorized `Scope.covers`)."""
    n = len(drone_ids)
    scope = stop.scope
    if scope.kind == FLEET:
        return np.ones(n, dtype=bool)
    if scope.kind == DRONE:
        out = np.zeros(n, dtype=bool)
        if scope.target in drone_ids:  # ids are unique in a batch
            out[drone_ids.index(scope.target)] = True
        return out
    poly = np.asarray(scope.polygon, dtype=np.float64)
    pos = np.where(known[:, None], position_m, 0.0)
    z_lo, z_hi = scope.z_m
    inside = points_in_polygon(pos[:, :2], poly) & (pos[:, 2] >= z_lo) & (pos[:, 2] <= z_hi)
    return inside | ~known


def apply_stops(
    batch: DecisionBatch,
    position_m: F64,
    stops: Sequence[Stop],
    land_speed_mps: float = LAND_SPEED_MPS,
) -> DecisionBatch:
    """`batch` with every row covered by a stop bound by it (the batch itself if none is).

    `position_m`: (N, 3) positions of the batch's rows, as in the fleet state it was decided
    from; rows whose pose is stale or invalid count as position unknown."""
    n = len(batch)
    if not stops or n == 0:
        return batch
    pose_bad = np.isin(batch.binding, (B_POSE_STALE, B_POSE_INVALID, B_INPUT_NONFINITE))
    known = np.isfinite(position_m).all(axis=1) & ~pose_bad
    winner = np.full(n, -1, dtype=np.int64)
    land = np.zeros(n, dtype=bool)
    # most restrictive first, then oldest: the first stop to cover a row names it
    order = sorted(stops, key=lambda s: (s.action != LAND, s.stamp_ns, s.stop_id))
    for k, stop in enumerate(order):
        cov = covered(stop, batch.drone_ids, position_m, known)
        winner[cov & (winner < 0)] = k
        if stop.action == LAND:
            land |= cov
    hit = winner >= 0
    if not hit.any():
        return batch
    z = np.where(known, position_m[:, 2], np.inf)
    descending = land & (z > TOUCHDOWN_M)
    limited = np.where(hit[:, None], 0.0, batch.limited_velocity_mps)
    limited[descending, 2] = -land_speed_mps
    return dataclasses.replace(
        batch,
        binding=np.where(hit, np.where(land, B_STOP_LAND, B_STOP), batch.binding),
        cap_mps=np.where(hit, np.where(land, land_speed_mps, 0.0), batch.cap_mps),
        limited_velocity_mps=limited,
        limited_yaw_rate_rps=np.where(hit, 0.0, batch.limited_yaw_rate_rps),
        stop_index=winner,
        stop_labels=tuple(stop.label for stop in order),
    )
