"""Synthetic multi-stage contact pulses with plate ringing, hitting J, F_max and Δt exactly.

A pulse is `n_stages` (3) adjacent lobes s_k(t) = a_k · sin(π x)^γ, x the position within the
lobe, filling [0, Δt]: a main lobe of relative width w_m and peak 1 between secondary lobes of
peak a_o (the paper's force-sample figure: several stages, the plate's restitution between
them). Damped plate ringing, −A_r · exp(−τ/τ_r) · sin(2π f_r τ), starts at each interior
junction; its first half-cycle is the negative excursion the paper's Stage 4 rectifies away.

Feasibility. A non-negative pulse on [0, Δt] with peak F_max carries at most F_max · Δt, so
the fill factor α = J / (F_max · Δt) must lie in (0, 1). A half-sine lobe has mean 2/π, so
    α = (2/π) · (w_m + a_o · (1 − w_m)).
For α ≤ 2/π: w_m = min(0.5, 0.6 · πα/2) and a_o follows from the equation above. For
α > 2/π all lobes take a_o = 1 and are flattened (γ < 1), γ solving mean(sin^γ) = α, where
mean(sin^γ) = Γ((γ+1)/2) / (√π · Γ(γ/2 + 1)).

Calibration. With the ringing added, the sampled signal's peak and rectified integral drift a
little from the design; the main and secondary amplitudes are then corrected by fixed-point
iteration until, on the sample grid, max s = F_max and ∫₀^Δt max(s, 0) dt = J to 1e-6.
For a rigid-body impact J = m · v · (1 + e), which is what `synth` asks for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import gamma as gamma_fn


def lobe_mean(gamma: float) -> float:
    """Mean of sin(πx)^γ over x in [0, 1]."""
    return float(gamma_fn((gamma + 1.0) / 2.0) / (math.sqrt(math.pi) * gamma_fn(gamma / 2.0 + 1.0)))


@dataclass(frozen=True)
class StageDesign:
    edges: np.ndarray  # (n+1,) lobe boundaries as fractions of Δt
    main: int  # index of the main lobe
    secondary_peak: float  # a_o, relative to the main lobe's peak
    gamma: float


def design_stages(fill: float, n_stages: int = 3) -> StageDesign:
    if not 0.0 < fill < 1.0:
        raise ValueError(
            f"J / (F_max·Δt) = {fill:.3f} must be in (0, 1): a non-negative pulse of peak F_max "
            "and duration Δt carries at most F_max·Δt"
        )
    if n_stages < 1:
        raise ValueError("n_stages must be >= 1")
    main = min(1, n_stages - 1)
    half_sine = 2.0 / math.pi
    if n_stages == 1:
        w_m, a_o = 1.0, 0.0
        gamma = (
            1.0
            if math.isclose(fill, half_sine)
            else float(brentq(lambda g: lobe_mean(g) - fill, 1e-3, 50.0))
        )
    elif fill <= half_sine:
        s = fill / half_sine
        w_m = min(0.5, 0.6 * s)
        a_o, gamma = (s - w_m) / (1.0 - w_m), 1.0
    else:
        w_m, a_o = 0.5, 1.0
        gamma = float(brentq(lambda g: lobe_mean(g) - fill, 1e-3, 1.0))
    n_sec = n_stages - 1
    # Secondary widths grow towards the end (the frame's rebound push is the longest).
    weights = np.arange(1, n_sec + 1, dtype=np.float64)
    sec_w = (1.0 - w_m) * weights / weights.sum() if n_sec else np.array([])
    widths = np.insert(sec_w, main, w_m)
    return StageDesign(np.concatenate(([0.0], np.cumsum(widths))), main, a_o, gamma)


def _lobes(t_rel: np.ndarray, duration_s: float, d: StageDesign) -> tuple[np.ndarray, np.ndarray]:
    """(main lobe, sum of secondary lobes), each with unit peak, on the sample times."""
    x = t_rel / duration_s
    main, sec = np.zeros_like(t_rel), np.zeros_like(t_rel)
    for k in range(d.edges.size - 1):
        lo, hi = d.edges[k], d.edges[k + 1]
        inside = (x >= lo) & (x <= hi)
        lobe = np.sin(math.pi * (x[inside] - lo) / (hi - lo)).clip(0.0) ** d.gamma
        (main if k == d.main else sec)[inside] += lobe
    return main, sec


def ringing(
    t_rel: np.ndarray, junctions_s: np.ndarray, amplitude_n: float, freq_hz: float, tau_s: float
) -> np.ndarray:
    out = np.zeros_like(t_rel)
    for tj in junctions_s:
        tau = t_rel - tj
        on = tau >= 0.0
        out[on] -= (
            amplitude_n * np.exp(-tau[on] / tau_s) * np.sin(2.0 * math.pi * freq_hz * tau[on])
        )
    return out


def rectified_integral(t_rel: np.ndarray, s: np.ndarray, duration_s: float) -> float:
    inside = (t_rel > 0.0) & (t_rel < duration_s)
    t = np.concatenate(([0.0], t_rel[inside], [duration_s]))
    f = np.concatenate(([0.0], np.maximum(s[inside], 0.0), [0.0]))
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def contact_force(
    t_rel: np.ndarray,
    f_max_n: float,
    impulse_ns: float,
    duration_s: float,
    n_stages: int = 3,
    ring_fraction: float = 0.12,
    ring_hz: float = 700.0,
    ring_tau_s: float = 0.0015,
) -> np.ndarray:
    """Noise-free measured force on the sample times `t_rel` (seconds since contact start)."""
    d = design_stages(impulse_ns / (f_max_n * duration_s), n_stages)
    ring = ringing(t_rel, d.edges[1:-1] * duration_s, ring_fraction * f_max_n, ring_hz, ring_tau_s)
    if d.gamma != 1.0:  # flattened lobes, all of one peak: calibrate γ (J) and the peak
        return _flattened(t_rel, f_max_n, impulse_ns, duration_s, d, ring)
    main, sec = _lobes(t_rel, duration_s, d)
    a_m, a_o = f_max_n, d.secondary_peak * f_max_n
    sec_area = rectified_integral(t_rel, sec, duration_s)
    for _ in range(100):
        s = a_m * main + a_o * sec + ring
        a_m *= f_max_n / float(s.max())
        s = a_m * main + a_o * sec + ring
        err_j = impulse_ns - rectified_integral(t_rel, s, duration_s)
        if abs(err_j) < 1e-7 * impulse_ns and abs(float(s.max()) - f_max_n) < 1e-7 * f_max_n:
            return s
        if sec_area > 0.0:
            a_o = max(0.0, a_o + err_j / sec_area)
        else:
            a_m += err_j / rectified_integral(t_rel, main, duration_s)
    raise ValueError(
        f"cannot realize a pulse with F_max = {f_max_n:.1f} N, J = {impulse_ns:.4f} N·s and "
        f"Δt = {1e3 * duration_s:.1f} ms on this sample grid"
    )


def _flattened(
    t_rel: np.ndarray,
    f_max_n: float,
    impulse_ns: float,
    duration_s: float,
    d: StageDesign,
    ring: np.ndarray,
) -> np.ndarray:
    def signal(gamma: float) -> np.ndarray:
        main, sec = _lobes(t_rel, duration_s, StageDesign(d.edges, d.main, 1.0, gamma))
        shape = main + sec
        amp = f_max_n
        for _ in range(50):
            amp *= f_max_n / float((amp * shape + ring).max())
        return amp * shape + ring

    def excess(gamma: float) -> float:
        return rectified_integral(t_rel, signal(gamma), duration_s) - impulse_ns

    if excess(1e-3) < 0.0 or excess(1.0) > 0.0:
        raise ValueError(
            f"cannot realize a pulse with F_max = {f_max_n:.1f} N, J = {impulse_ns:.4f} N·s and "
            f"Δt = {1e3 * duration_s:.1f} ms on this sample grid"
        )
    return signal(float(brentq(excess, 1e-3, 1.0, xtol=1e-9)))
