"""Property tests: caps move the right way when limits, masses and rules change."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from profiles.loading import list_airframes, load_airframe, load_body_regions, load_policy
from profiles.models import (
    AirframeProfile,
    BodyRegion,
    Contact,
    ForceMetric,
    ImpactModelKind,
    Policy,
    Polynomial,
)
from profiles.physics import bench_force_cap, force_cap, iso_transient_speed_mps

REGIONS = load_body_regions().regions
TOL = 1e-7


@cache
def _airframe(airframe_id: str) -> AirframeProfile:
    return load_airframe(airframe_id)


@cache
def _policy() -> Policy:
    return load_policy("default")


cases = st.fixed_dictionaries(
    {
        "airframe": st.sampled_from(list_airframes()),
        "model_index": st.integers(0, 1),
        "region": st.sampled_from(REGIONS),
        "metric": st.sampled_from(list(ForceMetric)),
        "kind": st.sampled_from(list(ImpactModelKind)),
        "extrapolation": st.sampled_from(["elastic", "hold"]),
        "transient": st.booleans(),
        "contact": st.sampled_from(["free", "clamped"]),
    }
)


def _resolve(case: dict):
    airframe = _airframe(case["airframe"])
    model = airframe.impact_models[min(case["model_index"], len(airframe.impact_models) - 1)]
    policy = _policy().model_copy(
        update={
            "force_metric": case["metric"],
            "impact_model": case["kind"],
            "extrapolation": case["extrapolation"],
            "transient_contact": case["transient"],
            # the transient multiplier is for free contact only (Policy refuses clamped + x2)
            "contact": "free" if case["transient"] else case["contact"],
        }
    )
    return airframe, model, policy


@settings(max_examples=40, deadline=None)
@given(case=cases, factors=st.tuples(st.floats(1.0, 10.0), st.floats(1.0, 10.0)))
def test_caps_never_rise_as_the_safety_factor_tightens(
    case: dict,
    factors: tuple[float, float],
) -> None:
    airframe, model, policy = _resolve(case)
    loose, tight = sorted(factors)
    cap_loose = force_cap(model, airframe, case["region"], policy.model_copy(
        update={"safety_factor": loose}))  # fmt: skip
    cap_tight = force_cap(model, airframe, case["region"], policy.model_copy(
        update={"safety_factor": tight}))  # fmt: skip
    assert cap_tight.force_limit_n <= cap_loose.force_limit_n
    assert cap_tight.speed_mps <= cap_loose.speed_mps + TOL
    assert 0.0 <= cap_tight.speed_mps <= airframe.max_speed_mps


@settings(max_examples=25, deadline=None)
@given(case=cases, f_star=st.floats(20.0, 500.0))
def test_stricter_rules_give_lower_bench_caps(case: dict, f_star: float) -> None:
    airframe, model, policy = _resolve(case)
    # the elastic bound (e = 1 outside the fit) never predicts less force than holding the fit
    elastic = bench_force_cap(model, airframe, policy.model_copy(
        update={"extrapolation": "elastic"}), f_star)  # fmt: skip
    hold = bench_force_cap(model, airframe, policy.model_copy(
        update={"extrapolation": "hold"}), f_star)  # fmt: skip
    assert elastic.speed_mps <= hold.speed_mps + TOL
    # a peak limit is stricter than the same number as an average limit (ratio >= 1)
    peak = bench_force_cap(model, airframe, policy.model_copy(
        update={"force_metric": ForceMetric.PEAK}), f_star)  # fmt: skip
    avg = bench_force_cap(model, airframe, policy.model_copy(
        update={"force_metric": ForceMetric.AVERAGE}), f_star)  # fmt: skip
    assert peak.speed_mps <= avg.speed_mps + TOL


masses = st.floats(0.01, 25.0)


@given(
    region=st.sampled_from(REGIONS),
    m=st.tuples(masses, masses),
    f=st.tuples(st.floats(1.0, 1000.0), st.floats(1.0, 1000.0)),
    contact=st.sampled_from(["free", "clamped"]),
)
def test_iso_cap_monotone_in_mass_and_force(
    region: BodyRegion, m: tuple[float, float], f: tuple[float, float], contact: Contact
) -> None:
    light, heavy = sorted(m)
    weak, strong = sorted(f)
    assert iso_transient_speed_mps(weak, heavy, region, contact) <= iso_transient_speed_mps(
        weak, light, region, contact
    ) * (1 + 1e-12)
    assert iso_transient_speed_mps(weak, light, region, contact) <= iso_transient_speed_mps(
        strong, light, region, contact
    ) * (1 + 1e-12)
    # and the energy balance it encodes: ½ m_eff v² = F² / (2k), m_eff = μ free, m_R clamped
    v = iso_transient_speed_mps(weak, light, region, contact)
    mu = 1.0 / (1.0 / region.effective_mass_kg + 1.0 / light)
    m_eff = light if contact == "clamped" else mu
    k = region.spring_constant_n_per_mm * 1000.0
    assert math.isclose(m_eff * v * v, weak * weak / k, rel_tol=1e-9)
    # a pinned body part never allows more speed than a free one
    free = iso_transient_speed_mps(weak, light, region, "free")
    assert iso_transient_speed_mps(weak, light, region, "clamped") <= free


@given(
    region=st.sampled_from(REGIONS),
    k=st.tuples(st.floats(1.0, 500.0), st.floats(1.0, 500.0)),
)
def test_iso_cap_falls_as_the_body_stiffens(region: BodyRegion, k: tuple[float, float]) -> None:
    soft, stiff = sorted(k)
    v_soft = iso_transient_speed_mps(100.0, 0.3, region.model_copy(
        update={"spring_constant_n_per_mm": soft}), "free")  # fmt: skip
    v_stiff = iso_transient_speed_mps(100.0, 0.3, region.model_copy(
        update={"spring_constant_n_per_mm": stiff}), "free")  # fmt: skip
    assert v_stiff <= v_soft * (1 + 1e-12)


coeff = st.floats(-10.0, 10.0)


@given(
    coeffs=st.lists(coeff, min_size=1, max_size=5),
    lo=st.floats(0.0, 10.0),
    width=st.floats(0.01, 10.0),
)
def test_polynomial_extrema_bound_every_sample(
    coeffs: list[float], lo: float, width: float
) -> None:
    hi = lo + width
    p = Polynomial(coeffs=tuple(coeffs), valid_speed_mps=(lo, hi))
    (v_min, p_min), (v_max, p_max) = p.extrema_on(lo, hi)
    assert lo <= v_min <= hi and lo <= v_max <= hi
    assert p(v_min) == p_min and p(v_max) == p_max
    samples = [p(float(v)) for v in np.linspace(lo, hi, 257)]
    scale = 1e-9 * (1.0 + max(abs(s) for s in samples))
    assert min(samples) >= p_min - scale
    assert max(samples) <= p_max + scale
