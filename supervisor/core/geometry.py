"""Vectorized geometry on state arrays: tilt from quaternions, point-in-polygon, speeds."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]


# A quaternion with a squared norm at or below this is degenerate: its tilt is NaN (unknown).
MIN_QUAT_NORM2 = 1e-12


def tilt_deg(quat_wxyz: F64) -> F64:
    """Angle between body z and world z for each (w, x, y, z) row, degrees in [0, 180].

    Non-unit quaternions are normalised; a zero or non-finite one gives NaN.
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    n2 = w * w + x * x + y * y + z * z  # not einsum: its FMA/summation order varies by CPU
    with np.errstate(invalid="ignore", divide="ignore"):
        c = 1.0 - 2.0 * (x * x + y * y) / n2
    c = np.where(n2 > MIN_QUAT_NORM2, c, np.nan)
    return np.degrees(np.arccos(np.minimum(np.maximum(c, -1.0), 1.0)))  # np.clip, cheaper


def points_in_polygon(xy: F64, polygon_xy: F64) -> Bool:
    """Even-odd rule for each point of `xy` (N, 2) against one polygon (P, 2)."""
    x = xy[:, 0:1]
    y = xy[:, 1:2]
    x0 = polygon_xy[:, 0][None, :]
    y0 = polygon_xy[:, 1][None, :]
    x1 = np.roll(polygon_xy[:, 0], -1)[None, :]
    y1 = np.roll(polygon_xy[:, 1], -1)[None, :]
    straddles = (y0 > y) != (y1 > y)
    # every edge is computed, straddled or not: a far point (y ~ 1e308) overflows to inf or
    # NaN on the edges it does not straddle, which the mask discards
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    crossings = straddles & (x < x_cross)
    return np.asarray(np.count_nonzero(crossings, axis=1) % 2 == 1)


def norms(v: F64) -> F64:
    """Row lengths of (N, 3) vectors, summed left to right (IEEE-reproducible, unlike einsum)."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return np.sqrt(x * x + y * y + z * z)
