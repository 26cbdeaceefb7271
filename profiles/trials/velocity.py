"""Stage 2, velocity from the rangefinder: median outlier rejection, then a Kalman filter.

1. A `median_window`-point (5) sliding median; a sample whose residual from the local median
   exceeds `outlier_sigma` (3) robust standard deviations σ of the rangefinder is an outlier
   and is dropped (non-finite samples too). σ = 1.4826 · MAD of the second differences / √6,
   floored at `min_range_sigma_m` and at q/√12 for a sensor of resolution q (the smallest
   step seen); a residual of 1.5 q or less is never an outlier.
2. A Kalman filter on x = [p, v] with the constant-acceleration discrete model
   F = [[1, dt], [0, 1]] and the window's acceleration a as a known input
   (p += v·dt + a·dt²/2, v += a·dt), Q = σ_s · g gᵀ with g = [dt²/2, dt] and σ_s = 0.01 m²/s⁴
   (the paper's "system variance"), R = σ² of the rangefinder. Outliers are skipped
   (prediction only).

Speeds at the contact boundaries. The pre-impact speed is the filter run forwards over the
approach window and extrapolated, with a, from its last sample to the contact start; the
rebound speed is the same filter run *backwards in time* over the rebound window (dt < 0 is
valid for this model) and extrapolated to the contact end. Neither filter sees the impact.
Without the acceleration input the paper's small σ_s makes the filter return about the
window's mean velocity, which rail friction (a few 0.1 m/s²) biases by a·T/2: v_i high, v_r
low, so e and EC_r read low (the non-conservative side). The window's acceleration is:

- the trolley accelerometer's mean over the window, when one is logged (the paper logs one),
  oriented by the contact: the distance's second derivative is positive through the impact
  (d' goes from −v_i to +v_r), so the accelerometer's sign is that of its integral there;
- otherwise the curvature 2·c₂ of a least-squares quadratic through the window's valid
  rangefinder samples. That is unbiased too, but noisier (about ±0.5 m/s² over 0.1 s at 2 mm
  noise, so v at the boundary moves by ±0.03 m/s): log the accelerometer.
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


def accelerometer_acceleration_mps2(
    time_s: np.ndarray,
    accel_mps2: np.ndarray,
    contact: tuple[float, float],
    window: tuple[float, float],
) -> float:
    """Mean accelerometer reading over `window`, as the distance's second derivative."""
    inside = (time_s >= contact[0]) & (time_s <= contact[1])
    orientation = float(np.sign(np.trapezoid(accel_mps2[inside], time_s[inside])))
    sel = (time_s >= window[0]) & (time_s < window[1])
    if not sel.any() or orientation == 0.0:
        return 0.0
    return orientation * float(accel_mps2[sel].mean())


def rangefinder_acceleration_mps2(
    time_s: np.ndarray, distance_m: np.ndarray, valid: np.ndarray
) -> float:
    """Curvature of a least-squares quadratic through the valid samples: d'' = 2·c₂."""
    t, d = time_s[valid], distance_m[valid]
    if t.size < 4:
        return 0.0
    c2 = np.polynomial.polynomial.polyfit(t - t.mean(), d, 2)[2]
    return 2.0 * float(c2)


def kalman_track(
    time_s: np.ndarray,
    distance_m: np.ndarray,
    valid: np.ndarray,
    process_variance: float,
    meas_sigma_m: float,
    accel_mps2: float = 0.0,
) -> KalmanTrack:
    """Filter the samples in the order given (reverse the arrays to filter backwards), with a
    constant acceleration `accel_mps2` (of the distance, m/s²) as the model's known input."""
    idx = np.flatnonzero(valid)
    if idx.size < 3:
        raise ValueError("fewer than 3 valid rangefinder samples")
    r = meas_sigma_m**2
    q = process_variance
    # Initial state from a least-squares line through the first valid samples.
    k0 = idx[: min(10, idx.size)]
    slope, icpt = np.polyfit(time_s[k0] - time_s[k0[0]], distance_m[k0], 1)
    p, v = float(icpt), float(slope)
    a = accel_mps2
    p00, p01, p11 = r, 0.0, 100.0
    t_prev = float(time_s[k0[0]])
    n = time_s.size
    out_p, out_v, out_sd = np.empty(n), np.empty(n), np.empty(n)
    ts, ds, ok = time_s.tolist(), distance_m.tolist(), valid.tolist()
    for k in range(n):
        dt = ts[k] - t_prev
        t_prev = ts[k]
        # predict
        g0, g1 = 0.5 * dt * dt, dt
        p, v = p + v * dt + a * g0, v + a * dt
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


def boundary_velocity(
    track: KalmanTrack, boundary_s: float, accel_mps2: float
) -> tuple[float, float]:
    """(velocity, its sd) of the track's last state, extrapolated with the window's constant
    acceleration to `boundary_s` (the contact start or end)."""
    v_last = float(track.velocity_mps[-1])
    return v_last + accel_mps2 * (boundary_s - float(track.time_s[-1])), float(
        track.velocity_sd_mps[-1]
    )
