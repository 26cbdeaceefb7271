"""Distance from each drone to its nearest person, shrunk by everything uncertain."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from supervisor.core.capmodel import CapModel
from supervisor.core.groups import Groups
from supervisor.core.state import FleetState, PersonSnapshot

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def person_distances_m(
    model: CapModel, fleet: FleetState, persons: PersonSnapshot, groups: Groups | None = None
) -> tuple[F64, I64]:
    """Nearest person per drone (distance, index). Persons are vertical segments from the
    floor to their height; the distance shrinks by the position uncertainty, the airframe
    radius, and how far the person may have walked since the frame was taken. With `groups`,
    a drone sees only its own instant's persons."""
    n, m = len(fleet), persons.position_m.shape[0]
    if m == 0:
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
    if groups is not None:
        return _grouped(model, fleet, persons, groups)
    h, walk = height_and_walk_m(model, persons)
    p = fleet.position_m
    dxy = p[:, None, :2] - persons.position_m[None, :, :2]
    z = p[:, 2:3]
    dz = z - np.minimum(np.maximum(z, 0.0), h[None, :])  # np.clip, without its ~3 µs wrapper
    dx, dy = dxy[..., 0], dxy[..., 1]
    with np.errstate(over="ignore"):  # a drone ~1e154 m away: +inf, far from everyone
        d = np.sqrt(dx * dx + dy * dy + dz * dz)  # left to right, as the scalar path sums
    d = d - persons.sigma_m[None, :] - walk[None, :] - model.radius_m[fleet.airframe_index][:, None]
    j = np.argmin(d, axis=1)
    return np.maximum(d[np.arange(n), j], 0.0), j.astype(np.int64)


def _grouped(
    model: CapModel, fleet: FleetState, persons: PersonSnapshot, groups: Groups
) -> tuple[F64, I64]:
    """The same per pair, each drone against its own instant's persons only: the persons are
    laid out (instant, slot), padded to the largest instant, and gathered per drone, so the
    work is drones × (persons of one instant), not drones × all persons."""
    n = len(fleet)
    g_of = groups.person_group
    counts = np.bincount(g_of, minlength=int(groups.row_group.max()) + 1)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(g_of)) - first[g_of]
    width = int(counts.max())

    def laid_out(values: F64, fill: float) -> F64:
        out = np.full((len(counts), width, *values.shape[1:]), fill)
        out[g_of, slot] = values
        return out[groups.row_group]

    h, walk = height_and_walk_m(model, persons)
    p = fleet.position_m
    where_p = laid_out(persons.position_m, 0.0)  # (N, width, 3)
    dxy = p[:, None, :2] - where_p[:, :, :2]
    z = p[:, 2:3]
    dz = z - np.minimum(np.maximum(z, 0.0), laid_out(h, 0.0))
    dx, dy = dxy[..., 0], dxy[..., 1]
    with np.errstate(over="ignore"):
        d = np.sqrt(dx * dx + dy * dy + dz * dz)
    d = d - laid_out(persons.sigma_m, 0.0) - laid_out(walk, 0.0)
    d = d - model.radius_m[fleet.airframe_index][:, None]
    real = laid_out(np.ones(len(g_of)), 0.0) > 0.0
    d = np.where(real, d, np.inf)
    j = np.argmin(d, axis=1)
    has = groups.has_persons
    near = np.where(has, np.maximum(d[np.arange(n), j], 0.0), np.inf)
    return near, np.where(has, first[groups.row_group] + j, -1).astype(np.int64)


def height_and_walk_m(model: CapModel, persons: PersonSnapshot) -> tuple[F64, F64]:
    """Each person's height (the reference where unknown) and how far they may have walked
    since their frame (reported speed, else the policy's human speed, times the age)."""
    ref_h = model.regions.reference_height_m
    h = np.where(np.isfinite(persons.height_m), persons.height_m, ref_h)
    walk = np.where(
        np.isfinite(persons.speed_bound_mps),
        persons.speed_bound_mps,
        model.policy.human_speed_mps,
    ) * (persons.age_ns * 1e-9)
    return h, walk
