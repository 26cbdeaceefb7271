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
    """Measured impact models bracketing each tilt; all models (flagged) beyond the range."""
    t_models = model.tilts_deg[af]  # (N, K) NaN-padded
    valid = ~np.isnan(t_models)
    t = tilt[:, None]
    le = valid & (t_models <= t)
    ge = valid & (t_models >= t)
    k = t_models.shape[1]
    below = np.where(le.any(1), k - 1 - np.argmax(le[:, ::-1], axis=1), -1)
    above = np.where(ge.any(1), np.argmax(ge, axis=1), -1)
    mask = np.zeros_like(valid)
    rows = np.arange(len(af))
    mask[rows[below >= 0], below[below >= 0]] = True
    mask[rows[above >= 0], above[above >= 0]] = True
    lo = np.nanmin(t_models, axis=1)
    hi = np.nanmax(t_models, axis=1)
    extrap = (tilt > hi + TILT_TOLERANCE_DEG) | (tilt < lo - TILT_TOLERANCE_DEG)
    return np.where(extrap[:, None], valid, mask), extrap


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
