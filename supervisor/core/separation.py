"""ISO/TS 15066-style protective separation distance (paper, eqs. iso-radius, iso-compact).

    S(v) = v·T_q + v·T_s + B + C,  T_s = v/a,  B = v²/(2a)   =>   S(v) = v·T_q + 1.5·v²/a + C

With a human approach speed v_h (ISO 13855 uses 1.6 m/s) the person closes in during the
response and the stop: S(v) += v_h·(T_q + v/a).

`separation_cap_mps` is the closed-form inverse: the largest v whose S(v) fits within distance d.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
# Distances beyond this are solved as this (1,000 km): the cap there exceeds any platform speed
# by orders of magnitude, and no intermediate of the root can overflow.
MAX_DISTANCE_M = 1.0e6


def separation_distance_m(
    speed_mps: float | F64,
    latency_s: float,
    decel_mps2: float | F64,
    margin_m: float,
    human_speed_mps: float = 0.0,
) -> float | F64:
    v = speed_mps
    return (
        v * latency_s
        + 1.5 * v * v / decel_mps2
        + margin_m
        + human_speed_mps * (latency_s + v / decel_mps2)
    )


def separation_cap_mps(
    distance_m: F64,
    latency_s: float,
    decel_mps2: float | F64,
    margin_m: float,
    human_speed_mps: float = 0.0,
) -> F64:
    """Largest v >= 0 with S(v) <= d; 0 where even a hovering drone is too close.

    Solves (1.5/a)·v² + (T_q + v_h/a)·v + (C + v_h·T_q - d) = 0 for its positive root, in the
    cancellation-free form v = -2c / (b + sqrt(b² - 4ac)), and never above sqrt(-c/a), the root
    with b = 0, which bounds it from above for every b >= 0. That bound keeps the answer finite
    where the first form divides by zero: T_q = v_h = 0 with a distance so small (subnormal)
    that b² - 4ac underflows to 0. Distances are capped at MAX_DISTANCE_M before solving, so no
    intermediate overflows (the cap there is far above any platform speed).
    Monotone non-decreasing in d. d = +inf gives +inf (no person); NaN gives 0.
    """
    d = np.minimum(np.asarray(distance_m, dtype=np.float64), MAX_DISTANCE_M)
    a = np.asarray(decel_mps2, dtype=np.float64)
    qa = 1.5 / a
    qb = latency_s + human_speed_mps / a
    qc = margin_m + human_speed_mps * latency_s - d
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        disc = qb * qb - 4.0 * qa * qc
        root = -2.0 * qc / (qb + np.sqrt(np.maximum(disc, 0.0)))
        v = np.where(qc < 0.0, np.minimum(root, np.sqrt(-qc / qa)), 0.0)
    v = np.where(np.isposinf(distance_m), np.inf, v)
    return np.asarray(np.where(np.isnan(d), 0.0, np.maximum(v, 0.0)))
