"""What the core precomputes at load (supervisor/core/capmodel.py) reaches every decision: the
force caps' provenance flags (a cap outside the fits' measured speed range, a non-monotonic
F(v)) on both core paths. Found by mutation testing: no test looked at either flag, so the
tables could have dropped them."""

from __future__ import annotations

import pytest

from profiles.models import AirframeProfile, ImpactModel, ImpactModelKind, Policy, Polynomial
from supervisor.core.capmodel import CapModel
from supervisor.core.engine import decide_vectorized
from supervisor.core.reasons import Binding, Flag
from tests.core.fleet_builders import NOW_NS, Scene, airframe, model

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
