"""`fleetsafe caps`: a safety card for one airframe under one policy.

For every impact model (orientation) and body region: the force limit F*, the force-limited
speed under the bench model (the policy's metric, and the other metric for comparison), the
ISO/TS 15066 transient model and their minimum, with the binding one marked. Then the
separation-limited speed against distance and the fused cap min(v_max, max(force, separation)).
The command itself (its arguments and the card cache) is `profiles.caps_command`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from profiles.loading import Loaded
from profiles.models import (
    AirframeProfile,
    BodyRegionTable,
    FixedRegion,
    ForceMetric,
    ImpactModel,
    ImpactModelKind,
    Policy,
)
from profiles.physics import (
    ForceCap,
    bench_force_cap,
    bench_force_n,
    force_limit_n,
    iso_force_cap,
    restitution_coefficient,
)

DISTANCES_M = (1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0)
LEGEND = (
    "flags: * binding under the policy's impact model;  E extrapolated (outside a fit's "
    "measured range);\n       ~ F(v) non-monotonic (smallest root taken);  N never reached "
    "below v_max (cap = v_max);\n       | F(v) jumps past F* where the E_r fit ends (cap = "
    "that end);  > the policy's fixed region"
)


@dataclass(frozen=True)
class RegionRow:
    region_id: str
    force_limit_n: float
    bench: ForceCap  # the policy's force metric
    bench_other: ForceCap  # the other metric, for comparison
    iso: ForceCap
    binding: ForceCap  # what the policy's impact model selects

    @property
    def min_mps(self) -> float:
        return min(self.bench.speed_mps, self.iso.speed_mps)


def region_rows(
    model: ImpactModel, airframe: AirframeProfile, regions: BodyRegionTable, policy: Policy
) -> list[RegionRow]:
    other_metric = ForceMetric.AVERAGE if policy.force_metric == ForceMetric.PEAK else "peak"
    other = policy.model_copy(update={"force_metric": ForceMetric(other_metric)})
    rows = []
    for region in regions.regions:
        f_star = force_limit_n(region, policy)
        bench = bench_force_cap(model, airframe, policy, f_star)
        iso = iso_force_cap(airframe, region, f_star, policy.contact)
        if policy.impact_model == ImpactModelKind.BENCH:
            binding = bench
        elif policy.impact_model == ImpactModelKind.ISO:
            binding = iso
        else:
            binding = bench if bench.speed_mps <= iso.speed_mps else iso
        bench_other = bench_force_cap(model, airframe, other, f_star)
        rows.append(RegionRow(region.id, f_star, bench, bench_other, iso, binding))
    return rows


def _cell(cap: ForceCap, binding: bool) -> str:
    flags = ("*" if binding else "") + ("E" if cap.extrapolated else "")
    flags += ("~" if cap.non_monotonic else "") + ("N" if cap.bound == "never_reached" else "")
    flags += "|" if cap.at_fit_edge else ""
    return f"{cap.speed_mps:6.2f} {flags:<5}"


def _fixed_region(policy: Policy) -> str | None:
    sel = policy.region_selection
    return sel.region if isinstance(sel, FixedRegion) else None


def _header(af: Loaded[AirframeProfile], pol: Loaded[Policy], reg: Loaded[BodyRegionTable]) -> str:
    a, p = af.model, pol.model
    sel = p.region_selection
    sel_text = (
        f"fixed {sel.region}"
        if isinstance(sel, FixedRegion)
        else f"altitude bands (margin {sel.margin_m:.2f} m; the most restrictive region wins)"
    )
    return "\n".join(
        [
            "fleetsafe safety card",
            f"  airframe  {a.id}: {a.name}",
            f"            m = {a.mass_kg:.3f} kg, v_max = {a.max_speed_mps:.2f} m/s, "
            f"a = {a.max_decel_mps2:.1f} m/s², radius = {a.radius_m:.2f} m",
            f"            {af.source}  sha256 {af.sha256[:16]}",
            f"  policy    {p.id}: force metric {p.force_metric.value}, contact {p.contact}, "
            "transient multiplier "
            f"{'on' if p.transient_contact else 'off'}, safety factor {p.safety_factor:.2f}, "
            f"impact model {p.impact_model.value}, extrapolation {p.extrapolation}",
            f"            contact {p.contact}: ISO model effective mass "
            + ("m_R (pinned: no recoil)" if p.contact == "clamped" else "μ = (1/m_H + 1/m_R)^-1")
            + "; bench model as measured (a rigid wall: clamped)",
            f"            region: {sel_text}",
            f"            T_q = {p.response_latency_s:.3f} s, C = {p.margin_m:.2f} m, "
            f"v_h = {p.human_speed_mps:.2f} m/s",
            f"            {pol.source}  sha256 {pol.sha256[:16]}",
            f"  regions   {reg.model.standard}",
            f"            {reg.source}  sha256 {reg.sha256[:16]}",
        ]
    )


def _force_section(model: ImpactModel, rows: list[RegionRow], policy: Policy) -> str:
    metric = policy.force_metric.value
    other = "average" if metric == "peak" else "peak"
    r_lo, r_hi = model.restitution.valid_speed_mps
    d_lo, d_hi = model.contact_duration_s.valid_speed_mps
    fixed = _fixed_region(policy)
    lines = [
        f"Force-limited speed (m/s), impact model tilt {model.tilt_deg:g}° "
        f"(E_r fit {r_lo:.3f}-{r_hi:.3f} m/s, Δt fit {d_lo:.3f}-{d_hi:.3f} m/s, "
        f"tested at {model.tested_speed_mps:.2f} m/s, peak/avg {model.peak_to_average_ratio:.3f})",
        f"   {'region':<15} {'F* (N)':>6}  {'bench ' + metric:<18}{'(bench ' + other + ')':<18}"
        f"{'iso':<13}{'min':>6}  binding",
    ]
    for row in rows:
        b_bind = row.binding is row.bench
        mark = ">" if row.region_id == fixed else " "
        lines.append(
            f" {mark} {row.region_id:<15} {row.force_limit_n:6.1f}  "
            f"{_cell(row.bench, b_bind)}      ({_cell(row.bench_other, False)})    "
            f"{_cell(row.iso, not b_bind)} {row.min_mps:6.2f}  {row.binding.model_kind.value}"
        )
    return "\n".join(lines)


def _separation_cap(
    distance_m: Sequence[float], airframe: AirframeProfile, policy: Policy
) -> tuple[npt.NDArray[np.float64], float]:
    """The core's closed form (imported here: profiles sits below the core in the layering,
    only this CLI edge reaches up)."""
    from supervisor.core.separation import separation_cap_mps, separation_distance_m

    d = np.asarray(distance_m, dtype=np.float64) - airframe.radius_m
    v = separation_cap_mps(
        d,
        policy.response_latency_s,
        airframe.max_decel_mps2,
        policy.margin_m,
        policy.human_speed_mps,
    )
    s_max = separation_distance_m(
        airframe.max_speed_mps,
        policy.response_latency_s,
        airframe.max_decel_mps2,
        policy.margin_m,
        policy.human_speed_mps,
    )
    return np.minimum(np.asarray(v), airframe.max_speed_mps), float(s_max) + airframe.radius_m


@dataclass(frozen=True)
class Separation:
    """The card's separation table: the force cap it fuses with, and one row per distance."""

    s_max_m: float  # S(v_max), plus the airframe's radius
    force_cap_mps: float
    force_region_id: str
    fixed: bool  # the policy's fixed region (else the worst region: altitude unknown)
    rows: tuple[tuple[float, float, float], ...]  # (distance_m, separation_mps, fused_mps)


def separation_table(
    airframe: AirframeProfile, policy: Policy, tables: list[list[RegionRow]], distances: list[float]
) -> Separation:
    fixed = _fixed_region(policy)
    ids = [r.region_id for r in tables[0]]
    per_region = np.array([[row.binding.speed_mps for row in t] for t in tables]).min(axis=0)
    r = ids.index(fixed) if fixed is not None else int(np.argmin(per_region))
    force_mps = float(per_region[r])
    _, s_max = _separation_cap([0.0], airframe, policy)
    ds = sorted({*distances, round(s_max, 3)})
    v_sep, _ = _separation_cap(ds, airframe, policy)
    rows = tuple(
        (float(d), float(v), min(airframe.max_speed_mps, max(force_mps, float(v))))
        for d, v in zip(ds, v_sep, strict=True)
    )
    return Separation(s_max, force_mps, ids[r], fixed is not None, rows)


def _separation_section(policy: Policy, sep: Separation) -> str:
    label = (
        f"region {sep.force_region_id}"
        if sep.fixed
        else f"worst region {sep.force_region_id} (altitude unknown here)"
    )
    lines = [
        "Separation-limited speed: S(v) = v·T_q + 1.5·v²/a + C"
        + (" + v_h·(T_q + v/a)" if policy.human_speed_mps > 0 else "")
        + f";  S(v_max) = {sep.s_max_m:.2f} m",
        f"fused cap = min(v_max, max(force cap, separation cap)), force cap "
        f"{sep.force_cap_mps:.2f} m/s = {label}, most severe orientation",
        "   distance (m)   separation (m/s)   fused (m/s)",
    ]
    for d, v, fused in sep.rows:
        note = "  <- S(v_max)" if abs(d - sep.s_max_m) < 5e-4 else ""
        lines.append(f"   {d:12.2f}   {v:16.2f}   {fused:11.2f}{note}")
    return "\n".join(lines)


def speed_rows(
    model: ImpactModel, airframe: AirframeProfile, policy: Policy
) -> list[tuple[float, bool, float, float, float]]:
    """(v, inside the E_r fit, e, F_avg, F_peak) at 0.5 m/s steps and the fit's key speeds."""
    lo, hi = model.restitution.valid_speed_mps
    v_max = airframe.max_speed_mps
    speeds = sorted({*np.arange(0.5, v_max + 1e-9, 0.5).round(3), lo, hi, model.tested_speed_mps})
    m, rule = airframe.mass_kg, policy.extrapolation
    return [
        (
            float(v),
            bool(lo <= v <= hi),
            restitution_coefficient(model, v, rule),
            bench_force_n(model, m, v, ForceMetric.AVERAGE, rule),
            bench_force_n(model, m, v, ForceMetric.PEAK, rule),
        )
        for v in speeds
    ]


def _speed_table(model: ImpactModel, airframe: AirframeProfile, policy: Policy) -> str:
    lines = [
        f"Predicted force against speed, tilt {model.tilt_deg:g}° "
        f"(extrapolation {policy.extrapolation})",
        "   v (m/s)   in fit      e    F_avg (N)   F_peak (N)",
    ]
    for v, inside, e, f_avg, f_peak in speed_rows(model, airframe, policy):
        yes = "yes" if inside else "no"
        lines.append(f"   {v:7.3f}   {yes:>6}  {e:6.3f}   {f_avg:9.1f}   {f_peak:10.1f}")
    return "\n".join(lines)


def zone_lines(policy: Policy) -> list[str]:
    out = []
    for z in policy.zones:
        lim = "no-fly" if z.speed_limit_mps == 0 else f"limit {z.speed_limit_mps} m/s"
        lim = "no hard limit" if z.speed_limit_mps is None else lim
        ov = z.overrides.model_dump(exclude_none=True) if z.overrides else {}
        out.append(f"   {z.id}: {lim}, z {list(z.z_range_m)} m, overrides {ov or 'none'}")
    return out


def render_card(
    af: Loaded[AirframeProfile],
    pol: Loaded[Policy],
    reg: Loaded[BodyRegionTable],
    speed_table: bool = False,
    distances: Sequence[float] = DISTANCES_M,
) -> str:
    airframe, policy = af.model, pol.model
    tables = [region_rows(m, airframe, reg.model, policy) for m in airframe.impact_models]
    parts = [_header(af, pol, reg)]
    parts += [
        _force_section(m, t, policy) for m, t in zip(airframe.impact_models, tables, strict=True)
    ]
    parts.append(LEGEND)
    sep = separation_table(airframe, policy, tables, list(distances))
    parts.append(_separation_section(policy, sep))
    if policy.zones:
        parts.append("\n".join(["Zones", *zone_lines(policy)]))
    if speed_table:
        parts += [_speed_table(m, airframe, policy) for m in airframe.impact_models]
    return "\n\n".join(parts) + "\n"
