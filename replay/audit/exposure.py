"""Exposure near people: time in the collaborative space and in policy zones, and the worst
predicted contact force per body region against its limit.

A drone is in the collaborative space of a person when its separation cap is below its
platform speed (closer than S(v_max), ISO/TS 15066's collaborative-space radius). When the
contact-force cap binds, contact at the commanded speed is possible: the bench model
(`profiles.physics.bench_force_n`, and the ISO transient model when the policy uses it) then
predicts the contact force at the output speed and at the measured speed less the speed
tolerance, which must stay within the region's limit F* (`force_limit_n`): "force limit met",
defined once in supervisor/core/force_limit.py for the audit and the demo alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from profiles.models import Policy
from profiles.physics import force_limit_n
from supervisor.core.capmodel import CapModel
from supervisor.core.force_limit import (
    SPEED_TOLERANCE_MPS,
    ForceLimitCheck,
    measured_speed_for_force,
    predicted_force_n,
    within_limit,
)

MAX_STEP_NS = 200_000_000  # a decision covers at most this long (longer is a gap)


@dataclass
class Exposure:
    model: CapModel
    fleet_airframe: dict[str, int]
    tolerance_mps: float = SPEED_TOLERANCE_MPS  # taken off the measured speed (force_limit)
    collaborative_s: dict[str, float] = field(default_factory=dict)
    zone_s: dict[str, float] = field(default_factory=dict)
    force_bound_s: dict[str, float] = field(default_factory=dict)
    worst: dict[str, dict[str, Any]] = field(default_factory=dict)
    # drone -> its last decision: (stamp, in collaborative space, force cap bound, zone id)
    _last: dict[str, tuple[int, bool, bool, str]] = field(default_factory=dict)
    # drone -> (x_m, y_m, measured speed) of its latest pose (shared with the series)
    latest_pose: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    _limits: dict[tuple[str, str], tuple[Policy, float]] = field(default_factory=dict)
    _forces: dict[tuple[Any, ...], float] = field(default_factory=dict)

    def _policy(self, zone_id: str) -> Policy:
        for v in self.model.variants[1:]:
            if self.model.policy.zones[v.zone_index].id == zone_id:
                return v.policy
        return self.model.policy

    def _limit(self, zone_id: str, region_id: str) -> tuple[Policy, float]:
        key = (zone_id, region_id)
        hit = self._limits.get(key)
        if hit is None:
            policy = self._policy(zone_id)
            region = self.model.regions.regions[self.model.regions.index(region_id)]
            hit = self._limits[key] = (policy, force_limit_n(region, policy))
        return hit

    def _force(self, af: int, d: Any, policy: Policy, speed_mps: float) -> float:
        key = (af, d.model_index, d.body_region, d.zone_id, speed_mps)
        f = self._forces.get(key)
        if f is None:  # capped outputs repeat the same speed: evaluate each once
            if len(self._forces) > 100_000:
                self._forces.clear()
            f = predicted_force_n(self.model, af, d.model_index, d.body_region, policy, speed_mps)
            self._forces[key] = f
        return f

    def feed_row(
        self, d: Any, drone: str, t_ns: int, binding: str, settled: bool, output_mps: float
    ) -> None:
        """One logged decision, its drone, stamp and binding read by the caller. `settled`: the
        cap has held for the response time, so the measured speed counts."""
        prev = self._last.get(drone)
        self._last[drone] = (
            t_ns,
            d.separation_cap_mps < d.platform_cap_mps,
            binding == "force",
            d.zone_id,
        )
        if prev is not None:
            self._account(drone, prev, min(t_ns - prev[0], MAX_STEP_NS) / 1e9)
        if binding != "force":
            return
        af = self.fleet_airframe.get(d.drone_id, 0)
        policy, limit = self._limit(d.zone_id, d.body_region)
        out = output_mps
        f_out = self._force(af, d, policy, out)
        meas = measured_speed_for_force(
            self.latest_pose.get(d.drone_id, (0.0, 0.0, 0.0))[2], self.tolerance_mps
        )
        f_meas = self._force(af, d, policy, meas) if settled else 0.0
        w = self.worst.setdefault(
            d.body_region,
            {
                "limit_n": limit,
                "output_force_n": 0.0,
                "output_ratio": 0.0,
                "measured_force_n": 0.0,
                "measured_ratio": 0.0,
                "decisions": 0,
            },
        )
        w["decisions"] += 1
        if f_out / limit > w["output_ratio"]:
            w.update(
                output_force_n=f_out,
                output_ratio=f_out / limit,
                limit_n=limit,
                output_speed_mps=out,
                output_at_ns=d.stamp_ns,
                output_drone=d.drone_id,
            )
        if settled and f_meas / limit > w["measured_ratio"]:
            w.update(
                measured_force_n=f_meas,
                measured_ratio=f_meas / limit,
                measured_limit_n=limit,
                measured_speed_mps=meas,
                measured_at_ns=d.stamp_ns,
                measured_drone=d.drone_id,
            )

    def _account(self, drone: str, last: tuple[int, bool, bool, str], dt_s: float) -> None:
        """The time since a drone's previous decision, by what that decision found."""
        _, collaborative, force_bound, zone_id = last
        if collaborative:
            self.collaborative_s[drone] = self.collaborative_s.get(drone, 0.0) + dt_s
        if force_bound:
            self.force_bound_s[drone] = self.force_bound_s.get(drone, 0.0) + dt_s
        if zone_id:
            key = f"{drone}/{zone_id}"
            self.zone_s[key] = self.zone_s.get(key, 0.0) + dt_s

    def result(self) -> dict[str, Any]:
        regions = {}
        for rid, w in self.worst.items():
            regions[rid] = {
                **w,
                "within_limit": within_limit(w["output_force_n"], w["limit_n"]),
                "measured_within_limit": within_limit(
                    w["measured_force_n"], w.get("measured_limit_n", w["limit_n"])
                ),
                "measured_speed_tolerance_mps": self.tolerance_mps,
            }
        return {
            "collaborative_space_s": self.collaborative_s,
            "force_cap_binding_s": self.force_bound_s,
            "policy_zone_s": self.zone_s,
            "contact_force_by_region": regions,
        }


def force_check(exposure: dict[str, Any]) -> ForceLimitCheck:
    """The report's worst ratios over every body region, as the shared "force limit met"."""
    regions = exposure.get("contact_force_by_region", {}).values()
    return ForceLimitCheck(
        output_ratio=max((r["output_ratio"] for r in regions), default=0.0),
        measured_ratio=max((r["measured_ratio"] for r in regions), default=0.0),
        decisions=sum(r["decisions"] for r in regions),
    )
