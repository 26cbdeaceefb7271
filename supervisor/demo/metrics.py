"""What the demo measures, evaluated with the core itself on ground truth (not the detector).

Per step and drone: the nearest person (distance d after the airframe radius) and the body region
the policy protects there. The *predicted contact force* at that instant is the force of hitting
that person if the drone began braking now: after the policy's response latency T_q at its
current speed v, then at the airframe's deceleration a, it reaches the person at

    v_i = sqrt(max(0, v² - 2 a (d - v T_q)))     (v_i = v when d <= v T_q)

and `profiles.physics.bench_force_n(v_i)` (the impact model of a level drone) is compared with
the region's force limit. The worst ratio over the run is reported, with the time during which
contact was possible at all (v_i > 0). Separately, within the policy's reach margin C of a
person (where a person reaching out could touch the drone), the force at the drone's actual
speed: the contact-force cap's own check.

The *reachability check* (supervisor/core/reachability.py) takes each drone's state, the command
it is about to fly and every person, on ground truth, and asks whether a contact above the force
cap is reachable under the separation models' stated assumptions (docs/closing.md): drone-steps
where one is, and the worst reachable contact force / limit, are reported for every run.

"Force limit met" is the audit's definition (supervisor/core/force_limit.py), applied to the
evaluator's own decisions on ground truth: while the force cap binds, the force at the output
speed, and at the measured speed less the tracking tolerance once the cap has held for the
response time, within the limit (`Summary.force_check`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from profiles.physics import bench_force_n, force_limit_n
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.force_limit import (
    SPEED_TOLERANCE_MPS,
    ForceLimitCheck,
    measured_speed_for_force,
    predicted_force_n,
)
from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.reachability import case_of, reach
from supervisor.core.reasons import Binding
from supervisor.core.separation import separation_distance_m
from supervisor.core.state import DetectionState, FleetState, Source

F64 = npt.NDArray[np.float64]
_T0_NS = 1_000_000_000_000


@dataclass
class Summary:
    duration_s: float
    crossings: int
    worst_force_n: float = 0.0
    worst_force_limit_n: float = float("nan")
    worst_force_region: str = "-"
    worst_force_speed_mps: float = 0.0
    worst_ratio: float = 0.0
    reach_ratio: float = 0.0  # worst force / limit at actual speed within the reach margin
    reach_force_n: float = 0.0
    reach_limit_n: float = float("nan")
    reach_time_s: float = 0.0
    collab_time_s: float = 0.0  # drone-seconds inside the collaborative radius S(cruise)
    contact_possible_s: float = 0.0
    min_distance_m: float = float("inf")
    max_speed_mps: float = 0.0
    limited_steps: int = 0
    bindings: dict[str, int] = field(default_factory=dict)
    reach_checked: int = 0  # drone-steps checked for a reachable over-limit contact
    reach_over: int = 0  # ... where one was reachable
    reach_worst_ratio: float = 0.0  # worst reachable contact force / limit
    reach_excess_mps: float = 0.0  # worst reachable contact speed above the force cap
    reach_excess_case: object = None  # (t_s, drone, Case) of that worst excess
    force_check: ForceLimitCheck = field(default_factory=ForceLimitCheck)

    @property
    def crossings_per_min(self) -> float:
        return self.crossings / self.duration_s * 60.0 if self.duration_s > 0 else 0.0


class Evaluator:
    def __init__(
        self, model: CapModel, n_drones: int, cruise_mps: float, person_height_m: float
    ) -> None:
        self.model = model
        self.fleet = FleetState([f"d{k + 1}" for k in range(n_drones)], [0] * n_drones)
        self.detections = DetectionState([Source("truth", 10**18)])
        self.airframe = model.airframes[0]
        self.impact = min(self.airframe.impact_models, key=lambda m: m.tilt_deg)
        p = model.policy
        self.collab_radius_m = float(
            separation_distance_m(
                cruise_mps,
                p.response_latency_s,
                self.airframe.max_decel_mps2,
                p.margin_m,
                p.human_speed_mps,
            )
        )
        self.person_height_m = person_height_m
        self.limits_n = [force_limit_n(r, p) for r in model.regions.regions]
        self.summary = Summary(0.0, 0)
        a = self.airframe
        self.response_ns = round((p.response_latency_s + a.max_speed_mps / a.max_decel_mps2) * 1e9)
        self._caps: list[deque[tuple[int, float]]] = [deque() for _ in range(n_drones)]
        self._last: DecisionBatch | None = None

    def check_reach(
        self, position_m: F64, velocity_mps: F64, flown_mps: F64, persons_m: F64
    ) -> None:
        """Before a step: from each drone's state, flying `flown_mps`, is a contact above its
        force cap reachable with any person (ground truth; force caps from the last step)?"""
        b = self._last
        if b is None:
            return
        p, a = self.model.policy, self.airframe
        accel = a.max_accel_mps2 if a.max_accel_mps2 is not None else a.max_decel_mps2
        window_s = p.response_latency_s + p.decision_period_s
        s = self.summary
        for i in range(len(position_m)):
            f = float(b.force_cap_mps[i])
            worst = 0.0
            worst_case = None
            for q in persons_m:
                c = case_of(
                    _t(position_m[i]), _t(velocity_mps[i]), _t(flown_mps[i]), _t(q),
                    self.person_height_m, a.radius_m, p.margin_m, p.human_speed_mps, accel,
                    a.max_decel_mps2, window_s, f,
                )  # fmt: skip
                r = reach(c)
                if r.contact_speed_mps > worst:
                    worst, worst_case = r.contact_speed_mps, c
            s.reach_checked += 1
            if worst > f * (1.0 + 1e-9):
                s.reach_over += 1
                if worst - f > s.reach_excess_mps:
                    s.reach_excess_mps = worst - f
                    s.reach_excess_case = (s.duration_s, i, worst_case)
            if worst > 0.0:
                force = bench_force_n(
                    self.impact, a.mass_kg, worst, p.force_metric, p.extrapolation
                )
                s.reach_worst_ratio = max(
                    s.reach_worst_ratio, force / self.limits_n[int(b.region_index[i])]
                )

    def observe(
        self, t_s: float, dt_s: float, position_m: F64, velocity_mps: F64, persons_m: F64
    ) -> None:
        now = _T0_NS + round(t_s * 1e9)
        f = self.fleet
        for i, drone in enumerate(f.ids):
            p, v = position_m[i], velocity_mps[i]
            f.apply_pose(
                Pose(drone, now, (p[0], p[1], p[2]), (1.0, 0.0, 0.0, 0.0), (v[0], v[1], v[2])), now
            )
            f.apply_command(VelocityCommand(drone, now, (v[0], v[1], v[2])), now)
        people = tuple(
            Person(f"p{k}", (float(q[0]), float(q[1]), float(q[2])), height_m=self.person_height_m)
            for k, q in enumerate(persons_m)
        )
        self.detections.apply(Detections("truth", now, people), now)
        b = decide(self.model, f, self.detections.snapshot(now), now, Timeouts())
        self._last = b
        s = self.summary
        s.duration_s += dt_s
        speed = np.linalg.norm(velocity_mps, axis=1)
        s.max_speed_mps = max(s.max_speed_mps, float(speed.max()))
        d = b.nearest_distance_m
        s.min_distance_m = min(s.min_distance_m, float(d.min()))
        s.collab_time_s += float((d < self.collab_radius_m).sum()) * dt_s
        pol = self.model.policy
        a = self.airframe.max_decel_mps2
        run_m = d - speed * pol.response_latency_s
        v_impact = np.where(
            run_m <= 0.0,
            speed,
            np.sqrt(np.maximum(0.0, speed**2 - 2.0 * a * np.maximum(run_m, 0.0))),
        )
        possible = v_impact > 1e-9
        s.contact_possible_s += float(possible.sum()) * dt_s
        for j in np.flatnonzero(possible).tolist():
            force = bench_force_n(
                self.impact,
                self.airframe.mass_kg,
                float(v_impact[j]),
                pol.force_metric,
                pol.extrapolation,
            )
            r = int(b.region_index[j])
            ratio = force / self.limits_n[r]
            if ratio > s.worst_ratio:
                s.worst_ratio = ratio
                s.worst_force_n = force
                s.worst_force_limit_n = self.limits_n[r]
                s.worst_force_region = b.region_ids[r]
                s.worst_force_speed_mps = float(v_impact[j])
        self._force_check(now, b, speed)
        for j in np.flatnonzero(d <= pol.margin_m).tolist():
            s.reach_time_s += dt_s
            force = bench_force_n(
                self.impact,
                self.airframe.mass_kg,
                float(speed[j]),
                pol.force_metric,
                pol.extrapolation,
            )
            limit = self.limits_n[int(b.region_index[j])]
            if force / limit > s.reach_ratio:
                s.reach_ratio, s.reach_force_n, s.reach_limit_n = force / limit, force, limit

    def _force_check(self, now_ns: int, b: DecisionBatch, speed: F64) -> None:
        """The shared "force limit met" rule on this step's decisions (force_limit.py)."""
        out = np.linalg.norm(b.limited_velocity_mps, axis=1)
        caps = b.cap_mps.tolist()
        check = self.summary.force_check
        for j, cap in enumerate(caps):
            window = self._caps[j]
            window.append((now_ns, cap))
            while len(window) > 1 and window[1][0] <= now_ns - self.response_ns:
                window.popleft()
            if int(b.binding[j]) != int(Binding.FORCE):
                continue
            r = int(b.region_index[j])
            region = b.region_ids[r]
            k = int(b.model_index[j])
            pol = self.model.policy
            f_out = predicted_force_n(self.model, 0, k, region, pol, float(out[j]))
            settled = max(c for _, c in window) <= cap + SPEED_TOLERANCE_MPS
            f_meas = None
            if settled:
                v = measured_speed_for_force(float(speed[j]), SPEED_TOLERANCE_MPS)
                f_meas = predicted_force_n(self.model, 0, k, region, pol, v)
            check.feed(f_out, f_meas, self.limits_n[r])


def _t(v: F64) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
