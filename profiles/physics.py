"""Impact physics: the paper's bench force model, ISO/TS 15066 transient contact, force caps.

Bench model (paper, eq. Favg):   F_avg(v) = m v (1 + e(v)) / Δt(v),   e(v) = sqrt(E_r(v))
Peak force:                      F_peak(v) = ratio * F_avg(v)   (ratio measured on the bench)
ISO/TS 15066 Annex A:            v_max = F / sqrt(m_eff k), k in N/m, where m_eff is
    free contact (the body part recoils):     μ = (1/m_H + 1/m_R)^-1 (Annex A's reduced mass)
    clamped contact (pinned, cannot recoil):  m_R, the drone's own mass: all of ½ m_R v² goes
                                              into the body part's deformation F²/(2k)

The bench model is measured against a rigid, immovable wall: a clamped contact. It applies
unchanged to both contact types (for free contact it is an upper bound: a recoiling body part
takes less of the momentum).

A force cap is the largest speed at which the predicted contact force stays within the
region's limit: the smallest root of F(v) - F* on [0, v_max] (paper, eq. force-root). It is
computed once when a profile and policy load (`force_cap_table`), never per message.

The ISO model predicts a peak (maximum) force, whatever the policy's force metric: Annex A's
limits are maxima, and peak >= average, so applying it to an average-metric policy only errs
on the safe side.

The separation distance S(v) and its inverse live in supervisor/core/separation.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from profiles.models import (
    AirframeProfile,
    BodyRegion,
    BodyRegionTable,
    Contact,
    ForceMetric,
    ImpactModel,
    ImpactModelKind,
    Policy,
)

GRID_POINTS = 4001
ROOT_XTOL = 1e-9


def restitution_coefficient(model: ImpactModel, speed_mps: float, extrapolation: str) -> float:
    """e(v) = sqrt(E_r(v)), with the policy's rule outside the fit's measured range."""
    lo, hi = model.restitution.valid_speed_mps
    if lo <= speed_mps <= hi:
        er = model.restitution(speed_mps)
    elif extrapolation == "elastic":
        return 1.0
    else:
        er = model.restitution(min(max(speed_mps, lo), hi))
    return math.sqrt(min(max(er, 0.0), 1.0))


def contact_duration_s(model: ImpactModel, speed_mps: float) -> float:
    lo, hi = model.contact_duration_s.valid_speed_mps
    # Δt is held at the nearest end outside its range: the paper finds it speed-independent.
    return model.contact_duration_s(min(max(speed_mps, lo), hi))


def average_force_n(
    model: ImpactModel, mass_kg: float, speed_mps: float, extrapolation: str = "elastic"
) -> float:
    e = restitution_coefficient(model, speed_mps, extrapolation)
    return mass_kg * speed_mps * (1.0 + e) / contact_duration_s(model, speed_mps)


def bench_force_n(
    model: ImpactModel,
    mass_kg: float,
    speed_mps: float,
    metric: ForceMetric,
    extrapolation: str = "elastic",
) -> float:
    f = average_force_n(model, mass_kg, speed_mps, extrapolation)
    return f * model.peak_to_average_ratio if metric == ForceMetric.PEAK else f


def bench_force_grid_n(
    model: ImpactModel,
    mass_kg: float,
    speeds_mps: np.ndarray,
    metric: ForceMetric,
    extrapolation: str = "elastic",
) -> np.ndarray:
    """`bench_force_n` at many speeds at once, with the same floating-point operations in the
    same order, so every element equals the scalar value bit for bit (tested)."""
    v = np.asarray(speeds_mps, dtype=np.float64)
    lo, hi = model.restitution.valid_speed_mps
    inside = (lo <= v) & (v <= hi)
    er_at = v if extrapolation == "elastic" else np.minimum(np.maximum(v, lo), hi)
    er = _horner(model.restitution.coeffs, er_at)
    e = np.sqrt(np.minimum(np.maximum(er, 0.0), 1.0))
    if extrapolation == "elastic":
        e = np.where(inside, e, 1.0)
    d_lo, d_hi = model.contact_duration_s.valid_speed_mps
    dt = _horner(model.contact_duration_s.coeffs, np.minimum(np.maximum(v, d_lo), d_hi))
    f = mass_kg * v * (1.0 + e) / dt
    return f * model.peak_to_average_ratio if metric == ForceMetric.PEAK else f


def _horner(coeffs: tuple[float, ...], v: np.ndarray) -> np.ndarray:
    acc = np.zeros_like(v)
    for c in reversed(coeffs):
        acc = acc * v + c
    return acc


def predicted_impulse_ns(model: ImpactModel, mass_kg: float, speed_mps: float) -> float:
    """Δp = m v (1 + e): what the bench's load cells integrate to."""
    return mass_kg * speed_mps * (1.0 + restitution_coefficient(model, speed_mps, "hold"))


def reduced_mass_kg(body_mass_kg: float, robot_mass_kg: float) -> float:
    return 1.0 / (1.0 / body_mass_kg + 1.0 / robot_mass_kg)


def iso_effective_mass_kg(region: BodyRegion, robot_mass_kg: float, contact: Contact) -> float:
    """The mass whose kinetic energy the body part absorbs: μ when free, m_R when clamped."""
    if contact == "clamped":
        return robot_mass_kg
    return reduced_mass_kg(region.effective_mass_kg, robot_mass_kg)


def iso_transient_speed_mps(
    force_n: float, robot_mass_kg: float, region: BodyRegion, contact: Contact
) -> float:
    """ISO/TS 15066 Annex A: the speed whose energy ½ m_eff v² equals F²/(2k)."""
    m_eff = iso_effective_mass_kg(region, robot_mass_kg, contact)
    k_n_per_m = region.spring_constant_n_per_mm * 1000.0
    return force_n / math.sqrt(m_eff * k_n_per_m)


def iso_contact_force_n(
    speed_mps: float, robot_mass_kg: float, region: BodyRegion, contact: Contact
) -> float:
    """The inverse: the peak force F = v sqrt(m_eff k) of a contact at `speed_mps`."""
    m_eff = iso_effective_mass_kg(region, robot_mass_kg, contact)
    return speed_mps * math.sqrt(m_eff * region.spring_constant_n_per_mm * 1000.0)


def force_limit_n(region: BodyRegion, policy: Policy) -> float:
    """F* for a region: the quasi-static limit, doubled etc. for permitted transient contact,
    divided by the safety factor."""
    f = region.quasi_static_force_n
    if policy.transient_contact and region.transient_permitted:
        f *= region.transient_multiplier
    return f / policy.safety_factor


@dataclass(frozen=True)
class ForceCap:
    """One force-limited speed, and how it was found."""

    speed_mps: float
    force_limit_n: float
    model_kind: ImpactModelKind  # which model bound (bench or iso) when kind is MIN
    bound: str  # "root": F(v) reaches F*; "never_reached": capped at v_max; "zero": F* <= F(0+)
    non_monotonic: bool  # F(v) decreases somewhere on [0, v_max]; the smallest root was taken
    extrapolated: bool  # the cap lies outside a fit's (E_r or Δt) measured speed range
    at_fit_edge: bool = False  # F(v) jumps past F* where the E_r fit's range ends: cap = that end


def _outside_fits(model: ImpactModel, speed_mps: float) -> bool:
    lo_r, hi_r = model.restitution.valid_speed_mps
    lo_d, hi_d = model.contact_duration_s.valid_speed_mps
    return not (lo_r <= speed_mps <= hi_r and lo_d <= speed_mps <= hi_d)


def bench_force_cap(
    model: ImpactModel, airframe: AirframeProfile, policy: Policy, force_limit: float
) -> ForceCap:
    """Smallest v in [0, v_max] with F(v) >= F*: bracketed on a grid, then bisected keeping
    F < F* on the low side, which is the one returned (never past the crossing)."""
    v_max = airframe.max_speed_mps
    kind = ImpactModelKind.BENCH

    def g(v: float) -> float:
        f = bench_force_n(model, airframe.mass_kg, v, policy.force_metric, policy.extrapolation)
        return f - force_limit

    grid = np.linspace(0.0, v_max, GRID_POINTS)
    forces = bench_force_grid_n(
        model, airframe.mass_kg, grid, policy.force_metric, policy.extrapolation
    )
    excess = forces - force_limit
    non_monotonic = bool(np.any(np.diff(excess) < -1e-9))
    above = np.nonzero(excess >= 0.0)[0]
    if above.size == 0:
        extrapolated = _outside_fits(model, v_max)
        return ForceCap(v_max, force_limit, kind, "never_reached", non_monotonic, extrapolated)
    i = int(above[0])
    if i == 0:
        return ForceCap(0.0, force_limit, kind, "zero", non_monotonic, True)
    a, b = float(grid[i - 1]), float(grid[i])
    # A fit's range end inside the bracket is a possible jump (extrapolation switches rule
    # there): start the bracket at the last end still below F*.
    ends = sorted({*model.restitution.valid_speed_mps, *model.contact_duration_s.valid_speed_mps})
    for end in ends:
        if a <= end < b and g(end) < 0.0:
            a = end
    a_plus = math.nextafter(a, b)
    if g(a_plus) >= 0.0:  # F jumps past F* right after a: the safe side of the jump is a
        v, at_edge = a, a in ends
    else:
        v, at_edge = _bisect_safe_side(g, a_plus, b), False
    return ForceCap(v, force_limit, kind, "root", non_monotonic, _outside_fits(model, v), at_edge)


def _bisect_safe_side(g: Callable[[float], float], lo: float, hi: float) -> float:
    """With g(lo) < 0 <= g(hi): the last lo with g(lo) < 0 once hi - lo <= ROOT_XTOL."""
    while hi - lo > ROOT_XTOL:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # the floats are adjacent
            break
        if g(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return lo


def iso_force_cap(
    airframe: AirframeProfile, region: BodyRegion, force_limit: float, contact: Contact
) -> ForceCap:
    """The ISO/TS 15066 Annex A cap for the contact type, clipped to the airframe's max speed."""
    v_iso = iso_transient_speed_mps(force_limit, airframe.mass_kg, region, contact)
    reached = v_iso < airframe.max_speed_mps
    return ForceCap(
        min(v_iso, airframe.max_speed_mps),
        force_limit,
        ImpactModelKind.ISO,
        "root" if reached else "never_reached",
        False,
        False,
    )


def force_cap(
    model: ImpactModel, airframe: AirframeProfile, region: BodyRegion, policy: Policy
) -> ForceCap:
    f_star = force_limit_n(region, policy)
    if policy.impact_model == ImpactModelKind.ISO:
        return iso_force_cap(airframe, region, f_star, policy.contact)
    bench = bench_force_cap(model, airframe, policy, f_star)
    if policy.impact_model == ImpactModelKind.BENCH:
        return bench
    iso = iso_force_cap(airframe, region, f_star, policy.contact)
    return bench if bench.speed_mps <= iso.speed_mps else iso


@dataclass(frozen=True)
class ForceCapTable:
    """Force caps for one airframe under one policy: speed_mps[k, r] for impact model k
    (ordered by tilt) and body region r (ordered as in the region table)."""

    airframe_id: str
    tilts_deg: np.ndarray  # (K,)
    region_ids: tuple[str, ...]
    speed_mps: np.ndarray  # (K, R)
    caps: tuple[tuple[ForceCap, ...], ...]  # [k][r]


def force_cap_table(
    airframe: AirframeProfile, regions: BodyRegionTable, policy: Policy
) -> ForceCapTable:
    caps = tuple(
        tuple(force_cap(m, airframe, r, policy) for r in regions.regions)
        for m in airframe.impact_models
    )
    speed = np.array([[c.speed_mps for c in row] for row in caps], dtype=np.float64)
    speed.setflags(write=False)
    tilts = np.array([m.tilt_deg for m in airframe.impact_models], dtype=np.float64)
    tilts.setflags(write=False)
    return ForceCapTable(airframe.id, tilts, tuple(r.id for r in regions.regions), speed, caps)
