"""Distance from each drone to its nearest person, shrunk by everything uncertain."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from supervisor.core.capmodel import CapModel
from supervisor.core.state import FleetState, PersonSnapshot

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def person_distances_m(
    model: CapModel, fleet: FleetState, persons: PersonSnapshot
) -> tuple[F64, I64]:
    """Nearest person per drone (distance, index). Persons are vertical segments from the
    floor to their height; the distance shrinks by the position uncertainty, the airframe
    radius, and how far the person may have walked since the frame was taken."""
    n, m = len(fleet), persons.position_m.shape[0]
    if m == 0:
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
    ref_h = model.regions.reference_height_m
    h = np.where(np.isfinite(persons.height_m), persons.height_m, ref_h)
    walk = np.where(
        np.isfinite(persons.speed_bound_mps),
        persons.speed_bound_mps,
        model.policy.human_speed_mps,
    ) * (persons.age_ns * 1e-9)
    p = fleet.position_m
    dxy = p[:, None, :2] - persons.position_m[None, :, :2]
    z = p[:, 2:3]
    dz = z - np.minimum(np.maximum(z, 0.0), h[None, :])  # np.clip, without its ~3 µs wrapper
    dx, dy = dxy[..., 0], dxy[..., 1]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)  # left to right, as the scalar path sums
    d = d - persons.sigma_m[None, :] - walk[None, :] - model.radius_m[fleet.airframe_index][:, None]
    j = np.argmin(d, axis=1)
    return np.maximum(d[np.arange(n), j], 0.0), j.astype(np.int64)
