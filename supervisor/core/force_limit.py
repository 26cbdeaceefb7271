""" "Force limit met": the one definition the demo, the audit and the docs use.

While the contact-force cap binds (a touch at the commanded speed is possible), the contact
force predicted for the drone's airframe and tilt (the bench model, and the ISO transient model
when the policy uses it: `predicted_force_n`) must stay within the body region's limit F*
(`profiles.physics.force_limit_n`):

- **at the output speed**, every such decision: F(v_out) <= F*. This is the governor's own
  promise; not met, the audit FAILs.
- **at the measured speed**, once the cap has held for the response time (the drone has had
  time to comply): F(max(0, v_measured - tolerance)) <= F*, with the same speed tolerance that
  state compliance grants the drone's tracking (`SPEED_TOLERANCE_MPS`, the audit's
  `--tolerance-mps`). Not met, the audit WARNs: the drone flew faster than it was told.

The force limit is met when both hold. Pure functions: no clock, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

from profiles.models import ImpactModelKind, Policy
from profiles.physics import bench_force_n, iso_contact_force_n
from supervisor.core.capmodel import CapModel

SPEED_TOLERANCE_MPS = 0.05
_SLACK = 1e-9  # relative: a cap solved for F* gives F(cap) = F* to rounding


def predicted_force_n(
    model: CapModel, af: int, k: int, region_id: str, policy: Policy, speed_mps: float
) -> float:
    """The contact force at `speed_mps` of airframe `af` at impact model (tilt) `k` on a
    region, by the policy's impact model (the larger of both for `min`)."""
    frame = model.airframes[af]
    region = model.regions.regions[model.regions.index(region_id)]
    forces = []
    if policy.impact_model in (ImpactModelKind.BENCH, ImpactModelKind.MIN):
        m = frame.impact_models[min(k, len(frame.impact_models) - 1)]
        forces.append(
            bench_force_n(m, frame.mass_kg, speed_mps, policy.force_metric, policy.extrapolation)
        )
    if policy.impact_model in (ImpactModelKind.ISO, ImpactModelKind.MIN):
        # the policy's contact type: a clamped body part takes the drone's whole mass
        forces.append(iso_contact_force_n(speed_mps, frame.mass_kg, region, policy.contact))
    return max(forces)


def measured_speed_for_force(measured_mps: float, tolerance_mps: float) -> float:
    """The measured speed the force check uses: less the tracking tolerance, never below 0."""
    return max(0.0, measured_mps - tolerance_mps)


def within_limit(force_n: float, limit_n: float) -> bool:
    return force_n <= limit_n * (1.0 + _SLACK)


@dataclass
class ForceLimitCheck:
    """The worst force / limit ratios of a run, at the output and at the measured speed."""

    output_ratio: float = 0.0
    measured_ratio: float = 0.0
    decisions: int = 0  # decisions with the force cap binding

    def feed(self, output_force_n: float, measured_force_n: float | None, limit_n: float) -> None:
        self.decisions += 1
        self.output_ratio = max(self.output_ratio, output_force_n / limit_n)
        if measured_force_n is not None:
            self.measured_ratio = max(self.measured_ratio, measured_force_n / limit_n)

    @property
    def met(self) -> bool:
        return within_limit(self.output_ratio, 1.0) and within_limit(self.measured_ratio, 1.0)

    def describe(self) -> str:
        word = "met" if self.met else "NOT met"
        return (
            f"force limit {word} while the force cap bound ({self.decisions} decisions): worst "
            f"{self.output_ratio:.2f} of the limit at the output speed, "
            f"{self.measured_ratio:.2f} at the measured speed - {SPEED_TOLERANCE_MPS:g} m/s"
        )
