"""What the core precomputes at load (supervisor/core/capmodel.py) reaches every decision: the
force caps' provenance flags (a cap outside the fits' measured speed range, a non-monotonic
F(v)) on both core paths. Found by mutation testing: no test looked at either flag, so the
tables could have dropped them."""

from __future__ import annotations

import math

import pytest

from profiles.models import (
    AirframeProfile,
    ImpactModel,
    ImpactModelKind,
    Policy,
    PolicyOverrides,
    Polynomial,
    Zone,
)
from profiles.physics import force_cap
from supervisor.core.capmodel import CapModel
from supervisor.core.engine import decide_vectorized
from supervisor.core.reasons import Binding, Flag
from supervisor.core.state import FleetState
from tests.core.fleet_builders import NOW_NS, Scene, airframe, impact, model, regions

PROVENANCE = Flag.SPEED_EXTRAPOLATED | Flag.NON_MONOTONIC_FIT


def _flags(cap_model: CapModel, path: str) -> tuple[Binding, Flag]:
    """The binding and the provenance flags of one drone next to a person (force cap)."""
    s = Scene(cap_model, 1)
    s.persons([(1.5, 1.0, 0.0)])
    s.pose(0, (1.0, 1.0, 1.0))
    s.command(0, (2.0, 0.0, 0.0))
    if path == "fast":
        b = s.decide()
    else:
        b = decide_vectorized(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts)
    return Binding(int(b.binding[0])), Flag(int(b.flags[0])) & PROVENANCE


def _covering_fits() -> AirframeProfile:
    """The test airframe with its fits measured over 0-10 m/s: every cap inside the range."""

    def wide(m: ImpactModel) -> ImpactModel:
        return m.model_copy(
            update={
                "restitution": Polynomial(coeffs=m.restitution.coeffs, valid_speed_mps=(0.0, 10.0)),
                "contact_duration_s": Polynomial(
                    coeffs=m.contact_duration_s.coeffs, valid_speed_mps=(0.0, 10.0)
                ),
            }
        )

    frame = airframe()
    return frame.model_copy(update={"impact_models": tuple(wide(m) for m in frame.impact_models)})


@pytest.mark.parametrize("path", ["fast", "vectorized"])
def test_a_bench_cap_outside_the_fits_range_is_flagged_and_one_inside_is_not(path: str) -> None:
    # bench, hold: the fits are valid over 3-4 m/s, the cap near a person is about 1.9 m/s
    outside = model(Policy(id="t", impact_model=ImpactModelKind.BENCH, extrapolation="hold"))
    assert _flags(outside, path) == (Binding.FORCE, Flag.SPEED_EXTRAPOLATED)
    inside = model(
        Policy(id="t", impact_model=ImpactModelKind.BENCH, extrapolation="hold"),
        frames=[_covering_fits()],
    )
    assert _flags(inside, path) == (Binding.FORCE, Flag(0))


@pytest.mark.parametrize("path", ["fast", "vectorized"])
def test_a_cap_from_a_non_monotonic_force_curve_is_flagged(path: str) -> None:
    # bench, elastic: e = 1 below the fits' range and sqrt(0.146) inside it, so F(v) drops
    # at 3 m/s; the cap is the smallest root, flagged
    cap_model = model(Policy(id="t", impact_model=ImpactModelKind.BENCH, extrapolation="elastic"))
    assert _flags(cap_model, path) == (Binding.FORCE, PROVENANCE)


def _tilted(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2.0
    return (math.cos(h), math.sin(h), 0.0, 0.0)


def _chest_force_cap_mps(cap_model: CapModel, frames: list[int], tilt_deg: float) -> list[float]:
    """Force caps of drones with the given airframe indices, at a tilt, next to a person."""
    s = Scene(cap_model, len(frames))
    s.fleet = FleetState([f"d{i}" for i in range(len(frames))], frames)
    s.persons([(1.0, 0.0, 0.0)])
    for i in range(len(frames)):
        s.pose(i, (0.0, 3.0 * i, 1.2), quat=_tilted(tilt_deg))
        s.command(i, (2.0, 0.0, 0.0))
    fast = s.decide()
    ref = decide_vectorized(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts)
    assert fast.force_cap_mps.tolist() == ref.force_cap_mps.tolist()
    return [float(c) for c in fast.force_cap_mps]


def _three_models() -> AirframeProfile:
    """The test airframe with models at 0, 20 and 45°, the 45° one the most severe."""
    models = (
        impact(0.0, 0.146, 0.036, 3.32),
        impact(20.0, 0.13, 0.037, 3.4),
        impact(45.0, 0.5, 0.02, 3.6),
    )
    return airframe().model_copy(update={"id": "three-models", "impact_models": models})


def test_a_fleet_of_airframes_with_different_numbers_of_impact_models() -> None:
    """Found by mutation testing: every test fleet had one airframe (or airframes with as many
    impact models), so the padding of the shorter airframe's models was never exercised."""
    one = airframe(two_models=False).model_copy(update={"id": "one-model"})
    two = airframe()
    pol = Policy(id="bench", impact_model=ImpactModelKind.BENCH)
    three = _three_models()
    cap_model = model(pol, frames=[one, two, three])
    chest = regions().regions[1]
    c_one = force_cap(one.impact_models[0], one, chest, pol).speed_mps
    c0, c45 = (force_cap(m, two, chest, pol).speed_mps for m in two.impact_models)
    t0, t20, t45 = (force_cap(m, three, chest, pol).speed_mps for m in three.impact_models)
    assert c45 != c0
    for tilt, want_two, want_three in (
        (0.0, c0, t0),
        (45.0, c45, t45),
        (10.0, min(c0, c45), min(t0, t20)),
        (30.0, min(c0, c45), min(t20, t45)),
    ):
        got = _chest_force_cap_mps(cap_model, [0, 1, 2, 0], tilt)
        assert got == pytest.approx([c_one, want_two, want_three, c_one], rel=1e-12)


def test_a_tilt_takes_only_the_two_models_that_bracket_it() -> None:
    """Found by mutation testing: with two models every model brackets a tilt between them, so
    the neighbour tables could have been wrong. Models at 0, 20 and 45°, the 45° one the most
    severe: a tilt of 10° is bracketed by 0 and 20 only, and must not get the 45° cap."""
    frame = _three_models()
    models = frame.impact_models
    pol = Policy(id="bench", impact_model=ImpactModelKind.BENCH)
    chest = regions().regions[1]
    c0, c20, c45 = (force_cap(m, frame, chest, pol).speed_mps for m in models)
    assert c45 < min(c0, c20)
    cap_model = model(pol, frames=[frame])
    assert _chest_force_cap_mps(cap_model, [0], 10.0) == pytest.approx([min(c0, c20)], rel=1e-12)
    assert _chest_force_cap_mps(cap_model, [0], 30.0) == pytest.approx([min(c20, c45)], rel=1e-12)


def test_no_airframe_is_refused_by_name() -> None:
    """Found by mutation testing: the message was never checked."""
    with pytest.raises(ValueError, match=r"^CapModel needs at least one airframe profile$"):
        CapModel([], regions(), Policy(id="t"))


def test_a_tilt_just_below_the_lowest_model_takes_that_model() -> None:
    """Found by mutation testing: every test airframe had its lowest model at 0°, so nothing
    checked a tilt below it within the tolerance (not extrapolated). Models at 10 and 45°:
    a drone tilted 7° is bracketed by the 10° model alone, and must get its cap, not none."""
    models = (impact(10.0, 0.146, 0.036, 3.32), impact(45.0, 0.112, 0.0383, 3.49))
    frame = airframe().model_copy(update={"impact_models": models})
    pol = Policy(id="bench", impact_model=ImpactModelKind.BENCH)
    c10, c45 = (force_cap(m, frame, regions().regions[1], pol).speed_mps for m in models)
    assert c10 != c45
    cap_model = model(pol, frames=[frame])
    assert _chest_force_cap_mps(cap_model, [0], 7.0) == pytest.approx([c10], rel=1e-12)


def test_a_zone_override_to_the_closing_model_needs_the_airframes_acceleration() -> None:
    """Found by mutation testing: only a base policy under the closing model was tried. A zone
    whose overrides switch to it needs max_accel_mps2 just as much (the closing caps grow with
    it); without it the model must refuse to load, naming the airframe, not fly on NaN."""
    closing = PolicyOverrides(separation="closing")
    zone = Zone(id="bay", polygon_xy_m=((-5, -5), (5, -5), (5, 5), (-5, 5)), overrides=closing)
    want = (
        r"^policy 't': separation = \"closing\" needs max_accel_mps2 in every airframe profile; "
        r"missing in \['testframe'\] \(docs/closing.md\)$"
    )
    with pytest.raises(ValueError, match=want):
        CapModel([airframe()], regions(), Policy(id="t", zones=(zone,)))


@pytest.mark.parametrize("path", ["fast", "vectorized"])
def test_a_drone_in_no_zone_has_zone_index_minus_one(path: str) -> None:
    """Found by mutation testing: the base policy's "no zone" index (-1, decision.py) was
    never pinned; a drone inside the zone has the zone's index."""
    zone = Zone(id="dock", polygon_xy_m=((35, -5), (45, -5), (45, 5), (35, 5)), speed_limit_mps=1.0)
    strict = Zone(
        id="packing",
        polygon_xy_m=((-5, -5), (5, -5), (5, 5), (-5, 5)),
        overrides=PolicyOverrides(safety_factor=4.0),
    )
    s = Scene(model(Policy(id="z", zones=(zone, strict))), 3)
    s.persons([(20.0, 20.0, 0.0)])
    for i, x in enumerate((40.0, 0.0, 20.0)):
        s.pose(i, (x, 0.0, 1.2))
        s.command(i, (1.0, 0.0, 0.0))
    if path == "fast":
        b = s.decide()
    else:
        b = decide_vectorized(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts)
    assert b.zone_index.tolist() == [0, 1, -1]


def test_an_airframe_is_found_by_id_and_an_unknown_one_named() -> None:
    """Found by mutation testing: `airframe_index` was not reached by the fast tests."""
    cap_model = model(frames=[airframe(), _three_models()])
    assert cap_model.airframe_index("three-models") == 1
    with pytest.raises(
        KeyError, match=r"unknown airframe 'cf2'; loaded: \['testframe', 'three-models'\]"
    ):
        cap_model.airframe_index("cf2")
