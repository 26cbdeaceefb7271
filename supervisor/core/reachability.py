"""Reachability: the worst contact one decision leaves reachable, under the stated assumptions.

Independent of how either separation model computes its caps: given one drone, one person,
the policy's timings, the airframe's accelerations and the limited command, it integrates the
worst case along the line from the drone to the person's nearest point and reports the worst
closing speed and the worst speed at which the drone could touch the person. Used by the
property tests (both models, random geometries) and by the demo's per-step check.

The assumptions (docs/closing.md, each a policy or profile parameter):

- T_r = T_q + P: the limited command holds, at worst, until a later decision can take effect.
- Over the window the drone's speed stays within S = max(|v0|, |u|) (it tracks, never
  overshooting its command's speed), and its velocity component towards the person's present
  nearest point within min(S, max(c0, u_c) + a_acc·t): it can turn, at most at a_acc.
- After the window it is held to the force cap f: its speed falls at a_dec until it is f, its
  closing component never above its value at the end of the window, nor above its speed.
- The person closes at v_h, from the start, in the worst direction.

Contact is reachable once the closed distance reaches d - C (C: the policy's reach margin).
A contact faster than f is reachable iff that happens while the drone is still faster than f.
Distances along the fixed initial line bound the true distance from below (the person's body
is convex, so every point of it lies beyond the nearest one along that line).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Reach:
    worst_closing_mps: float  # the most the drone can close on the person within the window
    contact_time_s: float  # earliest reachable contact (inf: none before the drone is at f)
    contact_speed_mps: float  # worst speed at a reachable contact (0.0: none reachable)

    def over_limit(self, force_cap_mps: float) -> bool:
        return self.contact_speed_mps > force_cap_mps * (1.0 + 1e-9) + 1e-12


@dataclass(frozen=True)
class Case:
    gap_m: float  # d - C
    closing_mps: float  # c0: the drone's velocity towards the person now
    speed_mps: float  # |v0|
    command_closing_mps: float  # u_c: the limited command's component towards the person
    command_speed_mps: float  # |u|
    person_speed_mps: float  # v_h
    accel_mps2: float
    decel_mps2: float
    window_s: float  # T_q + P
    force_cap_mps: float


def reach(c: Case) -> Reach:
    s = max(c.speed_mps, c.command_speed_mps)
    c_top = max(c.closing_mps, c.command_closing_mps)
    w = c.window_s
    closing_end = min(s, c_top + c.accel_mps2 * w)
    t_end = w + max(s - c.force_cap_mps, 0.0) / c.decel_mps2

    def speed(t: float) -> float:
        return s if t <= w else max(c.force_cap_mps, s - c.decel_mps2 * (t - w))

    def closing(t: float) -> float:
        if t <= w:
            return min(s, c_top + c.accel_mps2 * t)
        return min(closing_end, speed(t))

    def rate(t: float) -> float:
        return max(closing(t), 0.0) + c.person_speed_mps

    # the integrand is piecewise linear: these are all its kinks
    kinks = {0.0, w, t_end}
    if c.accel_mps2 > 0.0:
        kinks.add((s - c_top) / c.accel_mps2)
        kinks.add(-c_top / c.accel_mps2)
    if c.decel_mps2 > 0.0:
        kinks.add(w + (s - closing_end) / c.decel_mps2)
    knots = sorted(t for t in kinks if 0.0 <= t <= t_end and math.isfinite(t))
    worst_closing = max(closing_end, min(s, c_top))
    if c.gap_m <= 0.0:
        return Reach(worst_closing, 0.0, s)
    closed = 0.0
    for a, b in itertools.pairwise(knots):
        ra, rb = rate(a), rate(b)
        piece = 0.5 * (ra + rb) * (b - a)
        if closed + piece >= c.gap_m:  # contact inside [a, b]: solve the linear rate
            t = _solve(a, b, ra, rb, c.gap_m - closed)
            return Reach(worst_closing, t, speed(t) if t > 0.0 else s)
        closed += piece
    return Reach(worst_closing, math.inf, 0.0)


def _solve(a: float, b: float, ra: float, rb: float, left_m: float) -> float:
    """The t in [a, b] where the integral of the linear rate from a reaches left_m."""
    slope = (rb - ra) / (b - a) if b > a else 0.0
    if abs(slope) < 1e-15:
        return a + left_m / ra if ra > 0.0 else b
    # ra·x + slope·x²/2 = left  ->  x = (-ra + sqrt(ra² + 2·slope·left)) / slope
    x = (-ra + math.sqrt(max(ra * ra + 2.0 * slope * left_m, 0.0))) / slope
    return min(max(a + x, a), b)


def case_of(
    position_m: tuple[float, float, float],
    velocity_mps: tuple[float, float, float],
    command_mps: tuple[float, float, float],
    person_m: tuple[float, float, float],
    person_height_m: float,
    shrink_m: float,
    margin_m: float,
    person_speed_mps: float,
    accel_mps2: float,
    decel_mps2: float,
    window_s: float,
    force_cap_mps: float,
) -> Case:
    """The case of one drone and one person (a vertical segment, floor to height), its own
    geometry: `shrink_m` is what the distance loses to uncertainty and the airframe radius."""
    px, py, pz = position_m
    qz = min(max(pz, 0.0), person_height_m)
    r = (person_m[0] - px, person_m[1] - py, qz - pz)
    dist = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    e = (r[0] / dist, r[1] / dist, r[2] / dist) if dist > 0.0 else (0.0, 0.0, 0.0)

    def along(v: tuple[float, float, float]) -> float:
        return v[0] * e[0] + v[1] * e[1] + v[2] * e[2]

    def norm(v: tuple[float, float, float]) -> float:
        return math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)

    return Case(
        gap_m=dist - shrink_m - margin_m,
        # on the person's axis every direction is towards them
        closing_mps=along(velocity_mps) if dist > 0.0 else norm(velocity_mps),
        speed_mps=norm(velocity_mps),
        command_closing_mps=along(command_mps) if dist > 0.0 else norm(command_mps),
        command_speed_mps=norm(command_mps),
        person_speed_mps=person_speed_mps,
        accel_mps2=accel_mps2,
        decel_mps2=decel_mps2,
        window_s=window_s,
        force_cap_mps=force_cap_mps,
    )
