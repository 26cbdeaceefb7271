"""Validated data models: airframe profiles, ISO/TS 15066 body regions, facility policy.

Every model is frozen and refuses unknown fields, so a typo in a human-edited file is an error
rather than a silently ignored setting. Units are SI and appear in field names.

World frame (used everywhere in fleetsafe): right-handed, x and y horizontal in metres on the
facility floor plan, z up in metres with the floor at z = 0. Quaternions are (w, x, y, z) and
rotate the body frame (x forward, z up) into the world frame.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


class Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------- airframes


class Polynomial(Frozen):
    """p(v) = sum(coeffs[i] * v**i), coefficients in ascending order of power; v in m/s.

    `valid_speed_mps` is the closed speed interval the fit was made over. Outside it the
    model is extrapolated (and callers flag that), never silently trusted.
    """

    coeffs: tuple[FiniteFloat, ...] = Field(min_length=1, max_length=8)
    valid_speed_mps: tuple[NonNegFloat, NonNegFloat]

    @field_validator("valid_speed_mps")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise ValueError(f"must be [low, high] with low < high, got {list(v)}")
        return v

    def __call__(self, v: float) -> float:
        acc = 0.0
        for c in reversed(self.coeffs):
            acc = acc * v + c
        return acc

    def extrema_on(self, lo: float, hi: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Exact (speed, value) of the minimum and maximum of p on [lo, hi]: the ends and every
        real stationary point inside (roots of p'), so no sampling gap can hide a bad value."""
        candidates = [lo, hi]
        deriv = [i * c for i, c in enumerate(self.coeffs)][1:]
        scale = max((abs(c) for c in deriv), default=0.0)
        # Negligible leading terms (e.g. 1e-300 v^3) only make the root finder overflow.
        while deriv and abs(deriv[-1]) <= 1e-12 * scale:
            deriv.pop()
        if len(deriv) > 1:
            with np.errstate(all="ignore"):
                roots = np.roots(list(reversed(deriv)))
            for r in roots:
                if np.isfinite(r) and abs(r.imag) < 1e-9 and lo < r.real < hi:
                    candidates.append(float(r.real))
        values = [(v, self(v)) for v in candidates]
        return min(values, key=lambda t: t[1]), max(values, key=lambda t: t[1])


class Provenance(Frozen):
    source: str = Field(min_length=1)
    date: str = Field(min_length=4, description="ISO date of the campaign or of the fit")
    r2: float | None = Field(default=None, ge=-1e9, le=1.0)
    mae: NonNegFloat | None = None
    notes: str = ""


class BenchSpread(Frozen):
    """The rest of a bench table row (means ± one standard deviation over n_trials), kept for
    provenance and audit; the physics reads only ImpactModel's own fields."""

    impact_energy_j: PositiveFloat | None = None
    impact_energy_sd_j: NonNegFloat | None = None
    rebound_energy_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] | None = None
    rebound_energy_sd: NonNegFloat | None = None
    contact_duration_mean_s: PositiveFloat | None = None
    contact_duration_sd_s: NonNegFloat | None = None
    impulse_sd_ns: NonNegFloat | None = None


class ImpactModel(Frozen):
    """What the bench measured for one orientation of one airframe."""

    tilt_deg: Annotated[float, Field(ge=0.0, le=90.0)]
    restitution: Polynomial = Field(description="kinetic-energy restitution E_r(v) = (v_f/v)^2")
    contact_duration_s: Polynomial = Field(description="contact duration Δt(v) in seconds")
    peak_to_average_ratio: Annotated[float, Field(ge=1.0, le=20.0)]
    f_max_n: PositiveFloat = Field(description="mean peak force observed at tested_speed_mps")
    f_max_sd_n: NonNegFloat = 0.0
    tested_speed_mps: PositiveFloat
    n_trials: Annotated[int, Field(ge=1)]
    impulse_ns: PositiveFloat | None = Field(default=None, description="measured mean impulse J")
    range_margin_mps: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = Field(
        default=0.0,
        description="how far the fits' valid_speed_mps may reach beyond the trials' own speeds "
        "(stated, with its reason, in the file; profiles.trial_range derives the trials' range)",
    )
    provenance: Provenance
    spread: BenchSpread | None = Field(
        default=None, description="the bench table's other means and standard deviations"
    )

    @model_validator(mode="after")
    def _physical(self) -> ImpactModel:
        # Messages start with the field path relative to this model ("restitution.coeffs: ..."):
        # profiles.loading appends it to the location pydantic reports.
        lo, hi = self.restitution.valid_speed_mps
        (v_min, er_min), (v_max, er_max) = self.restitution.extrema_on(lo, hi)
        if er_max >= 1.0 or er_min < 0.0:
            v, er = (v_max, er_max) if er_max >= 1.0 else (v_min, er_min)
            why = (
                "a rebound cannot carry more energy than the impact (e = sqrt(E_r) must stay < 1)"
                if er >= 1.0
                else "a negative energy ratio has no real e = sqrt(E_r)"
            )
            raise ValueError(
                f"restitution.coeffs: E_r({v:.3f} m/s) = {er:.4f} is outside the allowed range "
                f"[0, 1) within valid_speed_mps {list(self.restitution.valid_speed_mps)}; {why}"
            )
        lo, hi = self.contact_duration_s.valid_speed_mps
        (v_min, dt_min), _ = self.contact_duration_s.extrema_on(lo, hi)
        if not dt_min > 0.0:
            raise ValueError(
                f"contact_duration_s.coeffs: Δt({v_min:.3f} m/s) = {dt_min:.5f} s; allowed range "
                f"is > 0 s over valid_speed_mps {list(self.contact_duration_s.valid_speed_mps)}"
            )
        return self


class AirframeProfile(Frozen):
    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$", max_length=64)
    name: str = Field(min_length=1)
    mass_kg: Annotated[float, Field(gt=0.0, le=25.0, allow_inf_nan=False)]
    max_speed_mps: Annotated[float, Field(gt=0.0, le=40.0, allow_inf_nan=False)]
    max_decel_mps2: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)]
    max_accel_mps2: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] | None = Field(
        default=None,
        description="the most the drone's velocity can change per second in any direction "
        "(thrust, not braking); the closing-speed separation model needs it (docs/closing.md)",
    )
    radius_m: Annotated[float, Field(ge=0.0, le=2.0)] = Field(
        default=0.0, description="half the airframe's span; reduces the distance to a person"
    )
    impact_models: tuple[ImpactModel, ...] = Field(min_length=1)
    notes: str = ""

    @model_validator(mode="after")
    def _sorted_unique(self) -> AirframeProfile:
        tilts = [m.tilt_deg for m in self.impact_models]
        if len(set(tilts)) != len(tilts):
            raise ValueError(f"impact_models: tilt_deg values must be unique, got {tilts}")
        if tilts != sorted(tilts):
            object.__setattr__(
                self, "impact_models", tuple(sorted(self.impact_models, key=lambda m: m.tilt_deg))
            )
        return self


# --------------------------------------------------------------------------- body regions


class BodyRegion(Frozen):
    """One ISO/TS 15066:2016 Annex A body region."""

    id: str = Field(pattern=r"^[a-z_]+$")
    name: str
    quasi_static_force_n: PositiveFloat
    transient_permitted: bool
    transient_multiplier: Annotated[float, Field(ge=1.0, le=10.0)] = 1.0
    effective_mass_kg: PositiveFloat
    spring_constant_n_per_mm: PositiveFloat
    # Anthropometric band, metres above the floor, for a person of reference height.
    height_band_m: tuple[NonNegFloat, NonNegFloat]

    @model_validator(mode="after")
    def _consistent(self) -> BodyRegion:
        if not self.transient_permitted and self.transient_multiplier != 1.0:
            raise ValueError("transient_multiplier: must be 1.0 where transient_permitted is false")
        lo, hi = self.height_band_m
        if not lo < hi:
            raise ValueError(f"height_band_m: must be [low, high] with low < high, got {[lo, hi]}")
        return self


class BodyRegionTable(Frozen):
    standard: str
    reference_height_m: PositiveFloat = 1.75
    regions: tuple[BodyRegion, ...] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> BodyRegionTable:
        ids = [r.id for r in self.regions]
        if len(set(ids)) != len(ids):
            raise ValueError(f"regions: ids must be unique, got {ids}")
        return self

    def index(self, region_id: str) -> int:
        for i, r in enumerate(self.regions):
            if r.id == region_id:
                return i
        raise KeyError(f"unknown body region {region_id!r}; known: {[r.id for r in self.regions]}")


# --------------------------------------------------------------------------- policy


class ForceMetric(StrEnum):
    PEAK = "peak"
    AVERAGE = "average"


class ImpactModelKind(StrEnum):
    BENCH = "bench"  # the paper's equation Favg with the airframe's fits
    ISO = "iso"  # ISO/TS 15066 Annex A transient contact: v = F / sqrt(mu k)
    MIN = "min"  # the more conservative of the two


class FixedRegion(Frozen):
    mode: Literal["fixed"] = "fixed"
    region: str = "chest"


class AltitudeBands(Frozen):
    """Map drone altitude (± its radius and a margin) onto every body region it could hit."""

    mode: Literal["altitude"] = "altitude"
    margin_m: NonNegFloat = 0.1
    # A person's height, when a detector reports it, scales the reference bands.
    scale_by_person_height: bool = True


RegionSelection = Annotated[FixedRegion | AltitudeBands, Field(discriminator="mode")]

# How the struck body part is held (ISO/TS 15066 Annex A). "free": it can recoil, and the
# energy goes into the reduced mass μ = (1/m_H + 1/m_R)^-1 (transient contact). "clamped": it
# is pinned (against a wall, racking) and cannot recoil, so the drone's whole kinetic energy
# goes into it: the effective mass is m_R alone (quasi-static contact).
Contact = Literal["free", "clamped"]
CLAMPED_TRANSIENT = (
    "transient_contact: the transient multiplier is for free contact; a clamped body part "
    'gets the quasi-static limits (set transient_contact = false, or contact = "free")'
)


class PolicyOverrides(Frozen):
    """The subset of a policy a zone may change."""

    force_metric: ForceMetric | None = None
    contact: Contact | None = None
    transient_contact: bool | None = None
    safety_factor: Annotated[float, Field(ge=1.0, le=10.0)] | None = None
    impact_model: ImpactModelKind | None = None
    response_latency_s: Annotated[float, Field(ge=0.0, le=5.0)] | None = None
    margin_m: Annotated[float, Field(ge=0.0, le=20.0)] | None = None
    human_speed_mps: Annotated[float, Field(ge=0.0, le=5.0)] | None = None
    separation: Literal["speed", "closing"] | None = None
    decision_period_s: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] | None = None
    region_selection: RegionSelection | None = None
    extrapolation: Literal["elastic", "hold"] | None = None


class Zone(Frozen):
    id: str = Field(pattern=r"^[A-Za-z0-9_\-]+$")
    polygon_xy_m: tuple[tuple[FiniteFloat, FiniteFloat], ...] = Field(min_length=3)
    z_range_m: tuple[FiniteFloat, FiniteFloat] = (-1e3, 1e3)
    speed_limit_mps: NonNegFloat | None = Field(default=None, description="0 means no-fly")
    overrides: PolicyOverrides | None = None

    @model_validator(mode="after")
    def _one_effect(self) -> Zone:
        if self.speed_limit_mps is None and self.overrides is None:
            raise ValueError("speed_limit_mps: a zone needs speed_limit_mps, overrides, or both")
        return self


class Policy(Frozen):
    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$")
    force_metric: ForceMetric = ForceMetric.PEAK
    contact: Contact = Field(
        default="clamped",
        description="'free' (the body part recoils: μ in the ISO model) or 'clamped' (pinned: "
        "m_R alone); the bench model, measured against a rigid wall, applies to both",
    )
    transient_contact: bool = False
    safety_factor: Annotated[float, Field(ge=1.0, le=10.0)] = 1.0
    impact_model: ImpactModelKind = ImpactModelKind.MIN
    response_latency_s: Annotated[float, Field(ge=0.0, le=5.0)] = 0.1
    margin_m: Annotated[float, Field(ge=0.0, le=20.0)] = 1.2
    human_speed_mps: Annotated[float, Field(ge=0.0, le=5.0)] = 0.0
    separation: Literal["speed", "closing"] = Field(
        default="speed",
        description="'speed': the separation cap limits the drone's whole speed (the paper's "
        "S(v)); 'closing': in the separation band it limits the velocity component towards each "
        "person, the tangential part stays free (docs/closing.md)",
    )
    decision_period_s: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = Field(
        default=0.02,
        description="P, the longest time between two limited commands reaching a drone (the "
        "command rate or the shim's watchdog period); the closing model's reach window is T_q + P",
    )
    region_selection: RegionSelection = Field(default_factory=FixedRegion)
    extrapolation: Literal["elastic", "hold"] = Field(
        default="elastic",
        description="outside a fit's measured speed range: 'elastic' bounds e by 1 (F <= 2mv/dt), "
        "'hold' keeps the fit's value at the nearest end of its range",
    )
    zones: tuple[Zone, ...] = ()

    @model_validator(mode="after")
    def _consistent(self) -> Policy:
        ids = [z.id for z in self.zones]
        if len(set(ids)) != len(ids):
            raise ValueError(f"zones: ids must be unique, got {ids}")
        if self.contact == "clamped" and self.transient_contact:
            raise ValueError(CLAMPED_TRANSIENT)
        for i, z in enumerate(self.zones):
            if z.overrides is None:
                continue
            o = z.overrides
            contact = o.contact if o.contact is not None else self.contact
            transient = (
                o.transient_contact if o.transient_contact is not None else (self.transient_contact)
            )
            if contact == "clamped" and transient:
                raise ValueError(f"zones[{i}].overrides.{CLAMPED_TRANSIENT}")
        return self

    def with_overrides(self, o: PolicyOverrides) -> Policy:
        upd = {k: v for k, v in o.model_dump(exclude_none=True).items()}
        if o.region_selection is not None:
            upd["region_selection"] = o.region_selection
        return self.model_copy(update={**upd, "zones": ()})
