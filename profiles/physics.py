"""Impact physics: the paper's bench force model, ISO/TS 15066 transient contact, force caps.

Bench model (paper, eq. Favg):   F_avg(v) = m v (1 + e(v)) / Δt(v),   e(v) = sqrt(E_r(v))
Peak force:                      F_peak(v) = ratio * F_avg(v)   (ratio measured on the bench)
ISO/TS 15066 Annex A (transient): v_max = F / sqrt(μ k),  μ = (1/m_H + 1/m_R)^-1, k in N/m

A force cap is the largest speed at which the predicted contact force stays within the
region's limit: the smallest root of F(v) - F* on [0, v_max] (paper, eq. force-root). It is
computed once when a profile and policy load (`force_cap_table`), never per message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from profiles.models import (
    AirframeProfile,
    BodyRegion,
    BodyRegionTable,
    ForceMetric,
    ImpactModel,
    ImpactModelKind,
    Policy,
)

GRID_POINTS = 4001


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


def predicted_impulse_ns(model: ImpactModel, mass_kg: float, speed_mps: float) -> float:
    """Δp = m v (1 + e): what the bench's load cells integrate to."""
    return mass_kg * speed_mps * (1.0 + restitution_coefficient(model, speed_mps, "hold"))


def reduced_mass_kg(body_mass_kg: float, robot_mass_kg: float) -> float:
    return 1.0 / (1.0 / body_mass_kg + 1.0 / robot_mass_kg)


def iso_transient_speed_mps(force_n: float, robot_mass_kg: float, region: BodyRegion) -> float:
    """ISO/TS 15066 Annex A: the speed whose energy F²/(2k) equals ½ μ v²."""
    mu = reduced_mass_kg(region.effective_mass_kg, robot_mass_kg)
    k_n_per_m = region.spring_constant_n_per_mm * 1000.0
    return force_n / math.sqrt(mu * k_n_per_m)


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
    extrapolated: bool  # the cap lies outside the restitution fit's measured speed range


def bench_force_cap(
    model: ImpactModel, airframe: AirframeProfile, policy: Policy, force_limit: float
) -> ForceCap:
    v_max = airframe.max_speed_mps
    grid = np.linspace(0.0, v_max, GRID_POINTS)
    forces = np.array(
        [
            bench_force_n(model, airframe.mass_kg, float(v), policy.force_metric, policy.extrapolation)
            for v in grid
        ]
    )
    non_monotonic = bool(np.any(np.diff(forces) < -1e-9))
    above = np.nonzero(forces >= force_limit)[0]
    lo, hi = model.restitution.valid_speed_mps
    if above.size == 0:
        return ForceCap(
            v_max, force_limit, ImpactModelKind.BENCH, "never_reached", non_monotonic,
            not lo <= v_max <= hi,
        )
    i = int(above[0])
    if i == 0:
        return ForceCap(0.0, force_limit, ImpactModelKind.BENCH, "zero", non_monotonic, True)

    def g(v: float) -> float:
        return (
            bench_force_n(model, airframe.mass_kg, v, policy.force_metric, policy.extrapolation)
            - force_limit
        )

    a, b = float(grid[i - 1]), float(grid[i])
    if g(a) < 0.0 < g(b):
        v = float(brentq(g, a, b, xtol=1e-9))
    else:  # a discontinuity (fit range edge) lies in the bracket: take its safe side
        v = a
    return ForceCap(v, force_limit, ImpactModelKind.BENCH, "root", non_monotonic, not lo <= v <= hi)


def force_cap(
    model: ImpactModel, airframe: AirframeProfile, region: BodyRegion, policy: Policy
) -> ForceCap:
    f_star = force_limit_n(region, policy)
    bench = bench_force_cap(model, airframe, policy, f_star)
    v_iso = iso_transient_speed_mps(f_star, airframe.mass_kg, region)
    iso = ForceCap(
        min(v_iso, airframe.max_speed_mps),
        f_star,
        ImpactModelKind.ISO,
        "root" if v_iso < airframe.max_speed_mps else "never_reached",
        False,
        False,
    )
    if policy.impact_model == ImpactModelKind.BENCH:
        return bench
    if policy.impact_model == ImpactModelKind.ISO:
        return iso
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
