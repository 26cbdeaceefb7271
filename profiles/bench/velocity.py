"""Stage 2, velocity from the rangefinder: median outlier rejection, then a Kalman filter.

1. A `median_window`-point (5) sliding median; a sample whose residual from the local median
   exceeds `outlier_sigma` (3) robust standard deviations σ of the rangefinder is an outlier
   and is dropped (non-finite samples too). σ = 1.4826 · MAD of the second differences / √6,
   floored at `min_range_sigma_m` and at q/√12 for a sensor of resolution q (the smallest
   step seen); a residual of 1.5 q or less is never an outlier.
2. A Kalman filter on x = [p, v] with the constant-acceleration (white-acceleration)
   discrete model F = [[1, dt], [0, 1]], Q = σ_s · g gᵀ with g = [dt²/2, dt] and σ_s = 0.01
   m²/s⁴ (the paper's "system variance"), R = σ² of the rangefinder. Outliers are skipped
   (prediction only).

The pre-impact speed is the filter run forwards over the approach window, ending at the
contact start; the rebound speed is the same filter run *backwards in time* over the rebound
window (dt < 0 is valid for this model), ending at the contact end. Neither filter sees the
impact, so neither lags across it. With the paper's small σ_s the filter is nearly
constant-velocity and returns about the window's mean velocity (rail friction biases v_i up
and v_r down by a·T/2); with a larger σ_s each direction tracks the speed at its own end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class OutlierResult:
    outlier: np.ndarray  # (M,) bool
    median_m: np.ndarray  # (M,) sliding median
    sigma_m: float  # robust σ of the rangefinder
    quantum_m: float  # its resolution, the smallest step between samples


def reject_outliers(
    distance_m: np.ndarray, window: int, n_sigma: float, min_sigma_m: float
) -> OutlierResult:
    half = window // 2
    finite = np.isfinite(distance_m)
    filled = np.where(
        finite,
        distance_m,
        np.interp(np.arange(distance_m.size), np.flatnonzero(finite), distance_m[finite]),
    )
    padded = np.pad(filled, half, mode="edge")
    med = np.median(sliding_window_view(padded, window), axis=1)
    resid = filled - med
    # σ from second differences (variance 6σ², trend-free at constant velocity, and robust by
    # the MAD): residuals from the median itself are deflated by exact zeros (the median is
    # one of the samples, and rangefinders quantize).
    d2 = filled[2:] - 2.0 * filled[1:-1] + filled[:-2]
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    # A quantizing sensor (TFmini-S: 1 cm) can make the MAD 0 or one step: its resolution
    # (smallest step seen) floors σ at q/√12, and a residual of one step is never an outlier.
    steps = np.abs(np.diff(filled))
    steps = steps[steps > 1e-9]
    quantum = float(steps.min()) if steps.size else 0.0
    sigma = max(MAD_TO_SIGMA * mad / np.sqrt(6.0), min_sigma_m, quantum / np.sqrt(12.0))
    outlier = ~finite | (np.abs(resid) > max(n_sigma * sigma, 1.5 * quantum))
    return OutlierResult(outlier, med, sigma, quantum)


@dataclass(frozen=True)
class KalmanTrack:
    time_s: np.ndarray  # (K,) in the order filtered
    position_m: np.ndarray
    velocity_mps: np.ndarray
    velocity_sd_mps: np.ndarray


def kalman_track(
    time_s: np.ndarray,
    distance_m: np.ndarray,
    valid: np.ndarray,
    process_variance: float,
    meas_sigma_m: float,
) -> KalmanTrack:
    """Filter the samples in the order given (reverse the arrays to filter backwards)."""
    idx = np.flatnonzero(valid)
    if idx.size < 3:
        raise ValueError("fewer than 3 valid rangefinder samples")
    r = meas_sigma_m**2
    q = process_variance
    # Initial state from a least-squares line through the first valid samples.
    k0 = idx[: min(10, idx.size)]
    slope, icpt = np.polyfit(time_s[k0] - time_s[k0[0]], distance_m[k0], 1)
    p, v = float(icpt), float(slope)
    p00, p01, p11 = r, 0.0, 100.0
    t_prev = float(time_s[k0[0]])
    n = time_s.size
    out_p, out_v, out_sd = np.empty(n), np.empty(n), np.empty(n)
    ts, ds, ok = time_s.tolist(), distance_m.tolist(), valid.tolist()
    for k in range(n):
        dt = ts[k] - t_prev
        t_prev = ts[k]
        # predict
        p = p + v * dt
        g0, g1 = 0.5 * dt * dt, dt
        p00, p01, p11 = (
            p00 + 2.0 * dt * p01 + dt * dt * p11 + q * g0 * g0,
            p01 + dt * p11 + q * g0 * g1,
            p11 + q * g1 * g1,
        )
        if ok[k]:
            s = p00 + r
            k0g, k1g = p00 / s, p01 / s
            y = ds[k] - p
            p, v = p + k0g * y, v + k1g * y
            p00, p01, p11 = (1.0 - k0g) * p00, (1.0 - k0g) * p01, p11 - k1g * p01
        out_p[k], out_v[k], out_sd[k] = p, v, p11**0.5
    return KalmanTrack(time_s.copy(), out_p, out_v, out_sd)


def final_velocity(track: KalmanTrack) -> tuple[float, float]:
    """(velocity, its sd) of the track's last state. Predicting it to the contact instant
    leaves v unchanged under this model (the sd grows only by the tiny process noise)."""
    return float(track.velocity_mps[-1]), float(track.velocity_sd_mps[-1])
