"""Which measured impact models and which body regions apply to each drone.

Orientation: the tilt from the pose quaternion selects the measured models that bracket it and
the most severe wins; beyond the measured range every model is a candidate (flagged).
Body region: one fixed region, or every region whose anthropometric band the drone's altitude
(± its radius and a margin) reaches; the most restrictive wins.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from profiles.models import AltitudeBands
from supervisor.core.capmodel import TILT_TOLERANCE_DEG, CapModel

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]


def impact_model_mask(model: CapModel, af: I64, tilt: F64) -> tuple[Bool, Bool]:
    """Measured impact models bracketing each tilt; all models (flagged) beyond the range.

    Model k brackets t when it is the last one at or below t (its successor is above t) or
    the first one at or above t (its predecessor is below t).
    """
    t_models = model.tilts_deg[af]  # (N, K) NaN-padded
    valid = model.models_valid[af]
    t = tilt[:, None]
    below = (t_models <= t) & (model.tilt_next_deg[af] > t)
    above = (t_models >= t) & (model.tilt_prev_deg[af] < t)
    extrap = (tilt > model.tilt_hi_deg[af] + TILT_TOLERANCE_DEG) | (
        tilt < model.tilt_lo_deg[af] - TILT_TOLERANCE_DEG
    )
    mask = valid & (below | above | extrap[:, None])
    return mask, extrap


def region_mask(
    model: CapModel, vi: int, z_m: F64, af: I64, near_height_m: F64
) -> tuple[Bool, Bool, Bool]:
    """Body regions a drone at altitude z could hit: fixed, or by altitude band."""
    policy = model.variants[vi].policy
    n = len(z_m)
    fixed = model.fixed_region(policy)
    none = np.zeros(n, dtype=bool)
    if fixed is not None:
        mask = np.zeros((n, model.n_regions), dtype=bool)
        mask[:, fixed] = True
        return mask, none, none
    sel = policy.region_selection
    assert isinstance(sel, AltitudeBands)
    scaled = np.asarray(np.isfinite(near_height_m) & sel.scale_by_person_height, dtype=bool)
    s = np.where(scaled, near_height_m / model.regions.reference_height_m, 1.0)
    reach = model.radius_m[af] + sel.margin_m
    lo = model.bands_m[None, :, 0] * s[:, None] - reach[:, None]
    hi = model.bands_m[None, :, 1] * s[:, None] + reach[:, None]
    zz = z_m[:, None]
    mask = (zz >= lo) & (zz <= hi)
    empty = np.asarray(~mask.any(axis=1), dtype=bool)
    if empty.any():  # outside every band: the nearest band (above the head: the skull)
        gap = np.maximum(lo - zz, zz - hi)
        nearest = np.argmin(gap, axis=1)
        mask[empty, nearest[empty]] = True
    return mask, empty, scaled
