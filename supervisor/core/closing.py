"""Closing-speed separation (policy `separation = "closing"`): limit what closes on a person.

ISO/TS 15066's speed and separation monitoring works with the robot's speed *towards* the
operator. Here every person counts, each along the line from the drone to the nearest point of
their body (a vertical segment, floor to height), at distance d (after the position
uncertainty, the walk since the frame and the airframe radius, as `proximity` shrinks it).

The guarantee (docs/closing.md has the argument and its assumptions): no contact above the
force cap f is reachable. A decision's command holds until a later decision can take effect,
T_r = T_q + P (response latency plus decision period). Over that window the drone's velocity
component towards the person exceeds the larger of its current one c0 and the command's u_c by
at most a_acc·T_r, and its speed stays within max(|v0|, |u|) =: v_w; the person closes at
v_h (the policy's, or their reported speed if larger). After the window a later decision can
hold the drone to the force cap, which it reaches braking at a_dec within t_b = (v_w - f)/a_dec,
its closing component not growing meanwhile. So the gap d - C closes by at most

    (max(c0, u_c) + a_acc·T_r + v_h) · (T_r + t_b)

before the drone is down to f, and the decision admits

    u_c <= c_allow = (d - C) / (T_r + t_b) - v_h - a_acc·T_r.

Where even the drone's current closing speed does not fit at its speed, the whole speed is
limited: W = f + a_dec·((d - C)/(c0⁺ + v_h + a_acc·T_r) - T_r) is the largest v_w for which it
does, and below W = f the force cap binds as under the speed model.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from profiles.models import Policy
from supervisor.core.capmodel import CapModel
from supervisor.core.decision import SAFETY_SHRINK
from supervisor.core.geometry import norms
from supervisor.core.groups import Groups
from supervisor.core.proximity import height_and_walk_m
from supervisor.core.state import FleetState, PersonSnapshot

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]


def person_geometry(
    model: CapModel,
    position_m: F64,
    airframe_index: I64,
    persons: PersonSnapshot,
    groups: Groups | None = None,
) -> tuple[F64, F64]:
    """Per drone and person: the unit vector from the drone to the person's nearest point
    (N, M, 3; zero where the drone is on the person's axis) and the distance d (N, M), shrunk
    as `proximity.person_distances_m` shrinks it (not clamped at 0); +inf for another
    instant's persons when `groups` stacks several."""
    h, walk = height_and_walk_m(model, persons)
    p = position_m
    q = persons.position_m
    rx = q[None, :, 0] - p[:, 0:1]
    ry = q[None, :, 1] - p[:, 1:2]
    z = p[:, 2:3]
    rz = np.minimum(np.maximum(z, 0.0), h[None, :]) - z
    with np.errstate(over="ignore"):  # a drone ~1e154 m away: +inf, no direction (below)
        dist = np.sqrt(rx * rx + ry * ry + rz * rz)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r = np.stack([rx, ry, rz], axis=-1)
        unit = np.where(dist[..., None] > 0.0, r / dist[..., None], 0.0)
    d = dist - persons.sigma_m[None, :] - walk[None, :] - model.radius_m[airframe_index][:, None]
    if groups is not None:
        d = np.where(groups.row_group[:, None] == groups.person_group[None, :], d, np.inf)
    # another instant's person, or a non-finite one (its instant hovers): no direction
    unit = np.where((np.isfinite(d) & np.isfinite(unit).all(axis=-1))[..., None], unit, 0.0)
    return unit, d


def person_speed_mps(persons: PersonSnapshot, policy_human_speed_mps: float) -> F64:
    """v_h per person: the policy's, or the person's reported speed where that is larger."""
    reported = np.where(np.isfinite(persons.speed_bound_mps), persons.speed_bound_mps, 0.0)
    return np.maximum(reported, policy_human_speed_mps)


def growth_mps(accel_mps2: F64, window_s: float) -> F64:
    """What the drone can add to its closing speed before a later decision takes effect."""
    return accel_mps2 * window_s


def whole_cap_mps(
    gap_m: F64, closing_mps: F64, approach_mps: F64, force_cap_mps: F64, decel_mps2: F64,
    window_s: float,
) -> F64:  # fmt: skip
    """The largest speed at the end of the window for which every person's current closing
    speed is admissible (N,); +inf with no person. `gap_m` is d - C (N, M), `closing_mps` c0,
    `approach_mps` v_h + a_acc·T_r (N, M)."""
    if gap_m.shape[1] == 0:
        return np.full(gap_m.shape[0], np.inf)
    rate = np.maximum(closing_mps, 0.0) + approach_mps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        time_s = np.where(gap_m > 0.0, gap_m / rate, -np.inf)  # gap > 0, rate 0: inf
        w = force_cap_mps[:, None] + decel_mps2[:, None] * (time_s - window_s)
    return np.asarray(np.maximum(w.min(axis=1), 0.0))


def closing_caps_mps(
    gap_m: F64, approach_mps: F64, end_speed_mps: F64, force_cap_mps: F64, decel_mps2: F64,
    window_s: float,
) -> F64:  # fmt: skip
    """c_allow per drone and person (N, M), for a drone whose speed at the end of the window is
    at most `end_speed_mps` (N,): +inf where that is within the force cap (any contact is)."""
    brake_s = np.maximum(end_speed_mps - force_cap_mps, 0.0) / decel_mps2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = gap_m / (window_s + brake_s)[:, None] - approach_mps
    c = np.where(np.isnan(c), -np.inf, c)  # gap -inf/0 or inf - inf: nothing admitted
    return np.where((end_speed_mps <= force_cap_mps)[:, None], np.inf, c)


def limit_closing(command_mps: F64, unit: F64, cap_mps: F64) -> tuple[F64, I64, F64]:
    """The command with its component towards each person j cut to cap_mps[:, j] (>= 0), the
    rest kept: each excess removed along that person's direction, in person order, then the
    whole command scaled down if removing one excess raised another. Returns the limited
    commands, the person whose excess was largest (-1 where none) and that person's cap."""
    n, m = cap_mps.shape
    u = command_mps.copy()
    lim = np.maximum(cap_mps, 0.0) * SAFETY_SHRINK
    worst = np.zeros(n)
    who = np.full(n, -1, dtype=np.int64)
    for j in range(m):
        e = unit[:, j, :]
        c = np.einsum("ij,ij->i", u, e)
        excess = np.where(c > lim[:, j], c - lim[:, j], 0.0)
        u = u - excess[:, None] * e
        more = excess > worst
        worst = np.where(more, excess, worst)
        who = np.where(more, j, who)
    if m > 1:  # (one person: the cut above is exact, within SAFETY_SHRINK)
        c = np.einsum("ijk,ik->ij", unit, u)
        if (c > lim).any():
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                ratio = np.where(c > lim, lim / c, 1.0)
            scale = ratio.min(axis=1)
            u = u * scale[:, None]
            who = np.where((who < 0) & (scale < 1.0), np.argmin(ratio, axis=1), who)
    rows = np.arange(n)
    cap = np.where(who >= 0, lim[rows, np.maximum(who, 0)] if m else np.inf, np.inf)
    return u, who, cap


class ClosingInputs:
    """What the closing-speed model needs per drone and person (closing.py), computed once per
    call; `whole_cap` per policy variant, `limit` once the caps are fused."""

    def __init__(
        self,
        model: CapModel,
        fleet: FleetState,
        pose_ok: Bool,
        pos: F64,
        persons: PersonSnapshot,
        groups: Groups | None,
        stale_source: I64,
        no_sources: Bool,
    ) -> None:
        af = fleet.airframe_index
        self.model = model
        self.persons = persons
        self.unit, self.d_m = person_geometry(model, pos, af, persons, groups)
        vel = np.where(pose_ok[:, None], fleet.velocity_mps, 0.0)
        self.speed_mps = norms(vel)
        self.c0_mps = np.einsum("ijk,ik->ij", self.unit, vel)  # c0 per person
        self.accel = model.max_accel_mps2[af]
        self.decel = model.max_decel_mps2[af]
        # a person may be anywhere (a stale source covers the drone, or none is configured):
        # no direction to limit, so the speed model's cap at distance 0 applies
        self.anywhere = (stale_source >= 0) | no_sources
        self._memo: dict[int, tuple[F64, F64, float]] = {}

    def _terms(self, p: Policy) -> tuple[F64, F64, float]:
        """(d - C, v_h + a_acc·T_r, T_r) per drone and person under policy p (memoized)."""
        got = self._memo.get(id(p))
        if got is None:
            window_s = p.response_latency_s + p.decision_period_s
            v_h = person_speed_mps(self.persons, p.human_speed_mps)
            approach = v_h[None, :] + growth_mps(self.accel, window_s)[:, None]
            got = (self.d_m - p.margin_m, approach, window_s)
            self._memo[id(p)] = got
        return got

    def whole_cap(self, p: Policy, force_mps: F64) -> F64:
        gap, approach, window_s = self._terms(p)
        return whole_cap_mps(gap, self.c0_mps, approach, force_mps, self.decel, window_s)

    def caps(self, end_speed: F64, force: F64, vbest: I64, skip: Bool) -> F64:
        """c_allow per drone and person for a speed at the end of the window of `end_speed`."""
        n, m = self.d_m.shape
        c_allow = np.full((n, m), np.inf)
        for vi, var in enumerate(self.model.variants):
            rows = vbest == vi
            if var.policy.separation != "closing" or not rows.any():
                continue
            gap, approach, window_s = self._terms(var.policy)
            c_v = closing_caps_mps(gap, approach, end_speed, force, self.decel, window_s)
            c_allow = np.where(rows[:, None], c_v, c_allow)
        return np.where(skip[:, None], np.inf, c_allow)

    def limit(
        self, cmd: F64, cap: F64, force: F64, vbest: I64, stops: Bool
    ) -> tuple[F64, I64, F64, Bool]:
        """The command limited under every person's closing cap. c_allow depends on the speed
        v_w the drone may have at the end of the window: at first max(|v0|, |command|) within
        the cap. Where a cap bound, that overstates v_w (the cut command is slower), so one
        refined v_w is tried: the fixed point of c = c_allow(t + c) towards the binding person
        (t: the command's speed across that person's line; t + c bounds the cut command's
        speed). It is kept only if the command limited under the caps at that v_w is still no
        faster than it, so every kept answer is admitted at a v_w its own speed stays within."""
        n, m = self.d_m.shape
        skip = self.anywhere | stops
        v_w = np.maximum(self.speed_mps, np.minimum(norms(cmd), cap))
        c_allow = self.caps(v_w, force, vbest, skip)
        limited, who, c_cap = limit_closing(cmd, self.unit, c_allow)
        active = who >= 0
        if active.any():
            v_fix = self._fixed_point(cmd, who, force, vbest)
            v_try = np.where(active, np.maximum(self.speed_mps, np.minimum(v_fix, cap)), v_w)
            c_try = self.caps(v_try, force, vbest, skip)
            u_try, who_try, cap_try = limit_closing(cmd, self.unit, c_try)
            ok = active & (v_try < v_w) & (np.minimum(norms(u_try), cap) <= v_try)
            limited = np.where(ok[:, None], u_try, limited)
            who, c_cap = np.where(ok, who_try, who), np.where(ok, cap_try, c_cap)
            c_allow = np.where(ok[:, None], c_try, c_allow)
        # outside the invariant: not even a command closing at 0 is admitted
        outside = (
            (np.maximum(self.c0_mps, 0.0) > c_allow).any(axis=1) if m else np.zeros(n, dtype=bool)
        )
        return limited, who, c_cap, outside

    def _fixed_point(self, cmd: F64, who: I64, force: F64, vbest: I64) -> F64:
        """t + c where (c + k)·(T_r + (t + c - f)/a_dec) = d - C towards person `who` (the
        positive root of that quadratic in c); +inf where no row has one."""
        rows = np.arange(len(who))
        j = np.maximum(who, 0)
        e = self.unit[rows, j]
        across = cmd - np.einsum("ij,ij->i", cmd, e)[:, None] * e
        t = norms(across)
        out = np.full(len(who), np.inf)
        for vi, var in enumerate(self.model.variants):
            if var.policy.separation != "closing":
                continue
            gap, approach, window_s = self._terms(var.policy)
            g, k = gap[rows, j], approach[rows, j]
            a = self.decel
            # c² + c·(k + a·T_r + t - f) + k·(a·T_r + t - f) - a·g = 0
            b = k + a * window_s + t - force
            q = k * (a * window_s + t - force) - a * g
            with np.errstate(invalid="ignore", over="ignore"):
                c = 0.5 * (-b + np.sqrt(b * b - 4.0 * q))
            fix = np.where(np.isfinite(c) & (c >= 0.0), t + c, np.inf)
            out = np.where((vbest == vi) & (who >= 0), fix, out)
        return out
