"""The one definition of "force limit met" (supervisor/core/force_limit.py): the predicted
contact force under each impact model, the measured speed the check uses, the limit's edge,
and the worst ratios a run keeps."""

from __future__ import annotations

import pytest

from profiles import loading
from profiles.models import AirframeProfile, BodyRegionTable, Policy
from profiles.physics import bench_force_n, iso_contact_force_n
from supervisor.core.capmodel import CapModel
from supervisor.core.force_limit import (
    SPEED_TOLERANCE_MPS,
    ForceLimitCheck,
    measured_speed_for_force,
    predicted_force_n,
    within_limit,
)


def _cognifly(impact_model: str) -> tuple[CapModel, Policy, AirframeProfile, BodyRegionTable]:
    regions = loading.load_body_regions_with_hash().model
    frame = loading.load_airframe_with_hash("cognifly-carbon").model
    base = loading.load_policy_with_hash("default", regions).model
    policy = base.model_copy(update={"impact_model": impact_model})
    return CapModel([frame], regions, policy), policy, frame, regions


def _bench_n(policy: Policy, frame: AirframeProfile, k: int, speed_mps: float) -> float:
    m = frame.impact_models[k]
    return bench_force_n(m, frame.mass_kg, speed_mps, policy.force_metric, policy.extrapolation)


def test_bench_prediction_is_the_measured_models_force() -> None:
    """Found by mutation testing: no test predicted a force under the bench or the min model.
    Under `bench` the prediction is the tilt's measured model's (peak) force, and an impact
    model index past the airframe's measured ones takes its last (most tilted) model."""
    model, policy, frame, _ = _cognifly("bench")
    for k in (0, 1):
        got = predicted_force_n(model, 0, k, "abdomen", policy, 1.0)
        assert got == _bench_n(policy, frame, k, 1.0)
    assert predicted_force_n(model, 0, 0, "abdomen", policy, 1.0) != _bench_n(policy, frame, 1, 1.0)
    past = predicted_force_n(model, 0, 7, "abdomen", policy, 1.0)
    assert past == _bench_n(policy, frame, len(frame.impact_models) - 1, 1.0)


def test_min_prediction_is_the_larger_force_of_bench_and_iso() -> None:
    """Found by mutation testing. `min` takes the smaller cap, so the larger predicted force:
    on the abdomen at 1 m/s the 45° bench model (68.5 N) is above the ISO clamped contact
    (52.0 N) and wins; on the skull the ISO force (201 N) is above the bench's and wins."""
    model, policy, frame, regions = _cognifly("min")
    iso = {
        r: iso_contact_force_n(
            1.0, frame.mass_kg, regions.regions[regions.index(r)], policy.contact
        )
        for r in ("abdomen", "skull_forehead")
    }
    bench = _bench_n(policy, frame, 1, 1.0)
    assert bench > iso["abdomen"] and iso["skull_forehead"] > bench
    assert predicted_force_n(model, 0, 1, "abdomen", policy, 1.0) == bench
    assert predicted_force_n(model, 0, 1, "skull_forehead", policy, 1.0) == iso["skull_forehead"]


def test_measured_speed_for_force_is_less_the_tolerance_never_below_zero() -> None:
    """Found by mutation testing: the tolerance's sign and the floor at 0 were never pinned."""
    assert measured_speed_for_force(0.5, 0.05) == pytest.approx(0.45, abs=1e-15)
    assert measured_speed_for_force(0.03, 0.05) == 0.0
    assert measured_speed_for_force(0.0, SPEED_TOLERANCE_MPS) == 0.0


def test_within_limit_accepts_the_limit_itself_to_rounding_and_nothing_above() -> None:
    """Found by mutation testing: a cap solved for F* gives F(cap) = F* to rounding, which must
    count as met; 0.1 % over the limit must not."""
    assert within_limit(120.0, 120.0)
    assert within_limit(120.0 * (1.0 + 1e-12), 120.0)
    assert not within_limit(120.0 * 1.001, 120.0)
    assert not within_limit(1.5 * 120.0, 120.0)


def test_force_limit_check_keeps_the_worst_ratios_and_says_whether_met() -> None:
    """Found by mutation testing: `ForceLimitCheck` (the demo's and the audit's "force limit
    met") had no unit test among the fast tests."""
    check = ForceLimitCheck()
    assert check.met and check.decisions == 0
    check.feed(60.0, None, 120.0)  # no measured speed yet (the cap has not held long enough)
    check.feed(90.0, 30.0, 120.0)
    check.feed(30.0, 60.0, 120.0)
    assert check.decisions == 3
    assert check.output_ratio == 0.75 and check.measured_ratio == 0.5
    assert check.met
    assert check.describe() == (
        "force limit met while the force cap bound (3 decisions): worst 0.75 of the limit at "
        f"the output speed, 0.50 at the measured speed - {SPEED_TOLERANCE_MPS:g} m/s"
    )
    over_measured = ForceLimitCheck()
    over_measured.feed(100.0, 126.0, 120.0)  # the drone flew faster than it was told
    assert not over_measured.met
    assert over_measured.describe().startswith("force limit NOT met while")
    assert "worst 0.83 of the limit at the output speed, 1.05 at the measured" in (
        over_measured.describe()
    )
    over_output = ForceLimitCheck()
    over_output.feed(121.0, None, 120.0)
    assert not over_output.met and over_output.measured_ratio == 0.0


@pytest.mark.parametrize("extrapolation", ["elastic", "hold"])
def test_bench_prediction_outside_the_fits_speed_range_follows_the_policy(
    extrapolation: str,
) -> None:
    """Found by mutation testing: no test predicted a force under `extrapolation = "hold"`.
    The cognifly fits are valid near 3 m/s only; at 1 m/s `elastic` takes e = 1 and `hold` the
    fit's value at the range's end, and the prediction must follow the policy."""
    model, base, frame, _ = _cognifly("bench")
    policy = base.model_copy(update={"extrapolation": extrapolation})
    lo, _hi = frame.impact_models[0].restitution.valid_speed_mps
    assert lo > 1.0
    got = predicted_force_n(model, 0, 0, "abdomen", policy, 1.0)
    assert got == _bench_n(policy, frame, 0, 1.0)
    other = "hold" if extrapolation == "elastic" else "elastic"
    assert got != _bench_n(policy.model_copy(update={"extrapolation": other}), frame, 0, 1.0)
