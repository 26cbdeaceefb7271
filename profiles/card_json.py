"""`fleetsafe caps --json`: the safety card as data (format `fleetsafe-caps/1`).

Every number the text card shows, at full precision (floats round-trip: the shortest repr),
with the binding model, the flags spelled out, the fits' valid ranges and each source file's
sha256. The pydantic models below are the schema; `docs/caps.schema.json` is their JSON Schema
(`python -m profiles.card_json --schema` writes it; a test checks the two agree and validates
real output against the file).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from profiles.card import (
    RegionRow,
    _fixed_region,
    region_rows,
    separation_table,
    speed_rows,
)
from profiles.loading import Loaded
from profiles.models import AirframeProfile, BodyRegionTable, ImpactModel, Policy
from profiles.physics import ForceCap

FORMAT: Literal["fleetsafe-caps/1"] = "fleetsafe-caps/1"


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Source(_Out):
    source: str = Field(description="package:profiles/data/... for shipped files, else the path")
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$", description="sha256 of the file's bytes")


class AirframeOut(Source):
    id: str
    name: str
    mass_kg: float
    max_speed_mps: float
    max_decel_mps2: float
    radius_m: float


class PolicyOut(Source):
    id: str
    force_metric: Literal["peak", "average"]
    contact: Literal["free", "clamped"]
    transient_contact: bool
    safety_factor: float
    impact_model: Literal["bench", "iso", "min"]
    extrapolation: Literal["elastic", "hold"]
    region_selection: dict[str, Any] = Field(description="as in the policy file")
    response_latency_s: float
    margin_m: float
    human_speed_mps: float


class RegionsOut(Source):
    standard: str


class CapOut(_Out):
    speed_mps: float
    model: Literal["bench", "iso"]
    force_metric: Literal["peak", "average"] | None = Field(
        description="the bench model's force metric; null for the ISO model (a peak force)"
    )
    bound: Literal["root", "never_reached", "zero"] = Field(
        description="root: F(v) reaches F* there; never_reached: cap = v_max; zero: F* <= F(0+)"
    )
    extrapolated: bool = Field(description="the cap lies outside a fit's valid range (card: E)")
    non_monotonic: bool = Field(description="F(v) falls somewhere on [0, v_max] (card: ~)")
    at_fit_edge: bool = Field(description="F(v) jumps past F* at a fit's range end (card: |)")


class RegionCapsOut(_Out):
    region_id: str
    force_limit_n: float = Field(description="F*: the limit, x multiplier, / safety factor")
    fixed_region: bool = Field(description="the policy's fixed region (card: >)")
    bench: CapOut = Field(description="bench model, the policy's force metric")
    bench_other_metric: CapOut = Field(description="bench model, the other metric (card: (...))")
    iso: CapOut = Field(description="ISO/TS 15066 Annex A for the policy's contact type")
    min_mps: float = Field(description="min(bench, iso)")
    binding: Literal["bench", "iso"] = Field(description="the model the policy selects (card: *)")
    cap_mps: float = Field(description="the force cap under the policy's impact model")


class SpeedRowOut(_Out):
    speed_mps: float
    in_fit: bool
    restitution: float = Field(description="e = sqrt(E_r), or the extrapolation rule's value")
    average_force_n: float
    peak_force_n: float


class ImpactModelOut(_Out):
    tilt_deg: float
    restitution_valid_speed_mps: tuple[float, float]
    contact_duration_valid_speed_mps: tuple[float, float]
    range_margin_mps: float
    tested_speed_mps: float
    peak_to_average_ratio: float
    regions: list[RegionCapsOut]
    force_against_speed: list[SpeedRowOut] = Field(description="the card's --speed-table")


class SeparationRowOut(_Out):
    distance_m: float
    separation_cap_mps: float
    fused_cap_mps: float


class SeparationOut(_Out):
    s_max_m: float = Field(description="S(v_max) plus the airframe's radius")
    force_cap_mps: float = Field(description="fused with: most severe orientation")
    force_cap_region_id: str
    force_cap_region_is_fixed: bool = Field(
        description="true: the policy's fixed region; false: the worst region (altitude unknown)"
    )
    rows: list[SeparationRowOut]


class ZoneOut(_Out):
    id: str
    speed_limit_mps: float | None = Field(description="0 is no-fly; null: no hard limit")
    z_range_m: tuple[float, float]
    overrides: dict[str, Any]


class CapsCard(_Out):
    """One safety card: an airframe under a policy, against the body-region table."""

    format: Literal["fleetsafe-caps/1"]
    airframe: AirframeOut
    policy: PolicyOut
    regions: RegionsOut
    impact_models: list[ImpactModelOut]
    separation: SeparationOut
    zones: list[ZoneOut]


def _cap(cap: ForceCap, metric: str | None) -> CapOut:
    return CapOut(
        speed_mps=cap.speed_mps,
        model="bench" if cap.model_kind.value == "bench" else "iso",
        force_metric=metric if cap.model_kind.value == "bench" else None,  # type: ignore[arg-type]
        bound=cap.bound,  # type: ignore[arg-type]
        extrapolated=cap.extrapolated,
        non_monotonic=cap.non_monotonic,
        at_fit_edge=cap.at_fit_edge,
    )


def _model_out(
    m: ImpactModel, rows: list[RegionRow], airframe: AirframeProfile, policy: Policy
) -> ImpactModelOut:
    metric = policy.force_metric.value
    other = "average" if metric == "peak" else "peak"
    fixed = _fixed_region(policy)
    return ImpactModelOut(
        tilt_deg=m.tilt_deg,
        restitution_valid_speed_mps=m.restitution.valid_speed_mps,
        contact_duration_valid_speed_mps=m.contact_duration_s.valid_speed_mps,
        range_margin_mps=m.range_margin_mps,
        tested_speed_mps=m.tested_speed_mps,
        peak_to_average_ratio=m.peak_to_average_ratio,
        regions=[
            RegionCapsOut(
                region_id=r.region_id,
                force_limit_n=r.force_limit_n,
                fixed_region=r.region_id == fixed,
                bench=_cap(r.bench, metric),
                bench_other_metric=_cap(r.bench_other, other),
                iso=_cap(r.iso, None),
                min_mps=r.min_mps,
                binding="bench" if r.binding is r.bench else "iso",
                cap_mps=r.binding.speed_mps,
            )
            for r in rows
        ],
        force_against_speed=[
            SpeedRowOut(
                speed_mps=v, in_fit=inside, restitution=e, average_force_n=fa, peak_force_n=fp
            )
            for v, inside, e, fa, fp in speed_rows(m, airframe, policy)
        ],
    )


def build_card(
    af: Loaded[AirframeProfile],
    pol: Loaded[Policy],
    reg: Loaded[BodyRegionTable],
    distances: Sequence[float],
) -> CapsCard:
    a, p = af.model, pol.model
    tables = [region_rows(m, a, reg.model, p) for m in a.impact_models]
    sep = separation_table(a, p, tables, list(distances))
    return CapsCard(
        format=FORMAT,
        airframe=AirframeOut(
            id=a.id,
            name=a.name,
            mass_kg=a.mass_kg,
            max_speed_mps=a.max_speed_mps,
            max_decel_mps2=a.max_decel_mps2,
            radius_m=a.radius_m,
            source=af.source,
            sha256=af.sha256,
        ),
        policy=PolicyOut(
            id=p.id,
            force_metric=p.force_metric.value,
            contact=p.contact,
            transient_contact=p.transient_contact,
            safety_factor=p.safety_factor,
            impact_model=p.impact_model.value,
            extrapolation=p.extrapolation,
            region_selection=p.region_selection.model_dump(mode="json"),
            response_latency_s=p.response_latency_s,
            margin_m=p.margin_m,
            human_speed_mps=p.human_speed_mps,
            source=pol.source,
            sha256=pol.sha256,
        ),
        regions=RegionsOut(standard=reg.model.standard, source=reg.source, sha256=reg.sha256),
        impact_models=[
            _model_out(m, t, a, p) for m, t in zip(a.impact_models, tables, strict=True)
        ],
        separation=SeparationOut(
            s_max_m=sep.s_max_m,
            force_cap_mps=sep.force_cap_mps,
            force_cap_region_id=sep.force_region_id,
            force_cap_region_is_fixed=sep.fixed,
            rows=[
                SeparationRowOut(distance_m=d, separation_cap_mps=v, fused_cap_mps=f)
                for d, v, f in sep.rows
            ],
        ),
        zones=[
            ZoneOut(
                id=z.id,
                speed_limit_mps=z.speed_limit_mps,
                z_range_m=z.z_range_m,
                overrides=z.overrides.model_dump(mode="json", exclude_none=True)
                if z.overrides
                else {},
            )
            for z in p.zones
        ],
    )


def card_json(
    af: Loaded[AirframeProfile],
    pol: Loaded[Policy],
    reg: Loaded[BodyRegionTable],
    distances: Sequence[float],
) -> str:
    return build_card(af, pol, reg, distances).model_dump_json(indent=2) + "\n"


def json_schema() -> str:
    schema = CapsCard.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = FORMAT
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    if sys.argv[1:] == ["--schema"]:
        sys.stdout.write(json_schema())
    else:
        print("usage: python -m profiles.card_json --schema", file=sys.stderr)
        raise SystemExit(2)
