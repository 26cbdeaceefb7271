"""Pipeline and fit parameters: every threshold of the paper's Stages 1–4, its value the default.

Paper values (Methods, "Stage 1" to "Stage 4"): 5-point median window, 3σ outlier rejection,
Kalman process variance σ_s = 0.01, 4th-order Butterworth at 1000 Hz, impact onset 6 N with
|v| > 2.5 m/s. The others (windows, gaps, tolerances) are this implementation's choices.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PipelineParams(_Frozen):
    # Stage 1: synchronisation and validation
    trigger_level_v: float = Field(
        default=2.5, description="TTL rising-edge level of the trigger column"
    )
    rate_tolerance: Annotated[float, Field(gt=0.0, lt=0.5)] = Field(
        default=0.01,
        description="allowed relative difference between a CSV's rate and the manifest's",
    )
    clip_run_samples: Annotated[int, Field(ge=2)] = Field(
        default=4,
        description="this many consecutive samples at a channel's extreme means it clipped",
    )
    clip_fraction: Annotated[float, Field(gt=0.5, le=1.0)] = Field(
        default=0.999, description="|sample| >= clip_fraction * full scale counts as clipped"
    )
    baseline_window_s: Pos = Field(
        default=0.03, description="force zero: mean of the record's first s"
    )
    # Stage 2: noise reduction and state estimation
    median_window: Annotated[int, Field(ge=3, le=51)] = 5
    outlier_sigma: Pos = 3.0
    min_range_sigma_m: Pos = Field(
        default=5e-4, description="floor of the robust σ of the rangefinder"
    )
    range_sigma_m: Pos | None = Field(
        default=None, description="rangefinder σ; None: estimated (MAD)"
    )
    process_variance: Pos = Field(
        default=0.01, description="σ_s: white-acceleration variance, m²/s⁴"
    )
    force_cutoff_hz: Pos = 1000.0
    force_filter_order: Annotated[int, Field(ge=1, le=10)] = 4
    # Stage 3: impact detection
    force_onset_n: Pos = 6.0
    contact_level_sigma: NonNeg = Field(
        default=3.0,
        description="contact ends where the force falls to this many noise σ above zero",
    )
    min_contact_level_n: NonNeg = 0.0
    min_impact_speed_mps: NonNeg = 2.5
    max_stage_gap_s: Pos = Field(
        default=0.008,
        description="force back above onset within this gap continues the same contact",
    )
    approach_window_s: Pos = Field(
        default=0.1, description="rangefinder span before contact for v_i"
    )
    rebound_guard_s: NonNeg = Field(default=0.005, description="skip this long after contact end")
    rebound_window_s: Pos = Field(
        default=0.15,
        description="rangefinder span after contact for v_r (0.15 s at the paper's ~1.4 m/s "
        "rebounds is ~0.2 m, inside its 300 mm rebound zone)",
    )
    min_segment_samples: Annotated[int, Field(ge=3)] = 10

    @field_validator("median_window")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"must be odd, got {v}")
        return v


class FitParams(_Frozen):
    max_degree: Annotated[int, Field(ge=0, le=4)] = Field(
        default=2, description="highest polynomial order tried for E_r(v) (and Δt(v) when 'poly')"
    )
    min_residual_dof: Annotated[int, Field(ge=1)] = Field(
        default=2, description="small-n guard: an order needs n >= order + 1 + min_residual_dof"
    )
    duration_model: Literal["constant", "poly"] = Field(
        default="constant", description="the paper recommends a material-specific constant Δt"
    )
    confidence: Annotated[float, Field(gt=0.5, lt=1.0)] = Field(
        default=0.95, description="one-sided level of the prediction bounds"
    )
    conservative: bool = Field(
        default=False,
        description="store the upper E_r bound and the lower Δt bound instead of the means",
    )
    range_margin_mps: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = Field(
        default=0.0,
        description="a fit's valid speed range is the trials' [min v_i, max v_i] widened by "
        "this much on each side (stored in the profile as range_margin_mps)",
    )
