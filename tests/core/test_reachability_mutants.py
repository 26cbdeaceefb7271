"""Found by mutation testing (issue 19, item 7, fifth session): the reachability checker
(`supervisor/core/reachability.py`) pinned to its stated assumptions on its own.

`test_reachability.py` uses the checker as the oracle of the governor's property tests: there
it only has to find no over-limit contact from admitted states, so a checker mutated to see
less (a shorter window, a missing kink, a wrong root) passed, as long as the one head-on case
and the one mutated governor were still caught. Here the checker's answer is held to a
numerical integration of the same assumptions (docs/closing.md, the module's docstring),
written independently of it: the closing rate sampled on a fine grid, integrated by the
trapezoid rule, the contact where the closed distance first reaches the gap. And its geometry
(`case_of`) and its threshold (`Reach.over_limit`) are checked by hand.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from supervisor.core.reachability import Case, Reach, _solve, case_of, reach

STEPS = 100_000


def _rates(c: Case, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(closing rate, drone speed) at times t, from the assumptions as stated."""
    s = max(c.speed_mps, c.command_speed_mps)
    c_top = max(c.closing_mps, c.command_closing_mps)
    w = c.window_s
    in_window = t <= w
    speed = np.where(in_window, s, np.maximum(c.force_cap_mps, s - c.decel_mps2 * (t - w)))
    closing_then = min(s, c_top + c.accel_mps2 * w)  # never more after the window
    closing = np.where(
        in_window,
        np.minimum(s, c_top + c.accel_mps2 * t),
        np.minimum(closing_then, speed),
    )
    return np.maximum(closing, 0.0) + c.person_speed_mps, speed


def reference(c: Case) -> tuple[float, float]:
    """(contact time, contact speed) by integrating on a grid up to the time the drone is at
    its force cap ((inf, 0.0): no contact before then)."""
    s = max(c.speed_mps, c.command_speed_mps)
    if c.gap_m <= 0.0:
        return 0.0, s
    t_end = c.window_s + max(s - c.force_cap_mps, 0.0) / c.decel_mps2
    t = np.linspace(0.0, t_end, STEPS + 1)
    rate = _rates(c, t)[0]
    closed = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    hit = np.nonzero(closed >= c.gap_m)[0]
    if len(hit) == 0:
        return math.inf, 0.0
    k = int(hit[0])
    if k == 0:
        return 0.0, s
    # within one grid step the rate is (nearly) constant: interpolate the closed distance
    f = (c.gap_m - closed[k - 1]) / (closed[k] - closed[k - 1])
    tc = float(t[k - 1] + f * (t[k] - t[k - 1]))
    return tc, float(_rates(c, np.array([tc]))[1][0])


def _case(**kw: float) -> Case:
    base = {
        "gap_m": 1.0,
        "closing_mps": 0.0,
        "speed_mps": 5.0,
        "command_closing_mps": 0.0,
        "command_speed_mps": 5.0,
        "person_speed_mps": 1.0,
        "accel_mps2": 10.0,
        "decel_mps2": 10.0,
        "window_s": 0.2,
        "force_cap_mps": 1.0,
    }
    base.update(kw)
    return Case(**base)


# A drone flying across at 5 m/s, starting to turn towards the person at 10 m/s² for the
# 0.2 s window (closing 0 -> 2 m/s), then braking at 10 m/s² to its force cap of 1 m/s, which
# it reaches at 0.6 s; the person walks in at 1 m/s. Rate (closing + 1): 1 -> 3 over [0, 0.2],
# 3 until the speed falls to 2 at 0.5 s, then 3 -> 2 at 0.6 s. Closed: 0.4 m by 0.2 s, 1.3 m
# by 0.5 s, 1.55 m by 0.6 s.
BY_HAND = [
    # gap, contact time, contact speed
    (0.3, (-1.0 + math.sqrt(7.0)) / 10.0, 5.0),  # x + 5x² = 0.3, in the window
    (0.4, 0.2, 5.0),  # exactly at the window's end, still at full speed
    (1.0, 0.4, 3.0),  # 0.6 m more at 3 m/s; braking since 0.2 s
    # 0.1 m more while the rate falls 3 -> 2: 3x - 5x² = 0.1
    (1.4, 0.5 + (3.0 - math.sqrt(7.0)) / 10.0, 5.0 - 10.0 * (0.3 + (3.0 - math.sqrt(7.0)) / 10.0)),
    (1.6, math.inf, 0.0),  # not before the drone is at its force cap
]


@pytest.mark.parametrize(("gap", "t_c", "v_c"), BY_HAND)
def test_a_turning_and_braking_drone_by_hand(gap: float, t_c: float, v_c: float) -> None:
    r = reach(_case(gap_m=gap))
    assert r.worst_closing_mps == pytest.approx(2.0, rel=1e-12)
    if math.isinf(t_c):
        assert r.contact_time_s == math.inf and r.contact_speed_mps == 0.0
    else:
        assert r.contact_time_s == pytest.approx(t_c, rel=1e-9, abs=1e-12)
        assert r.contact_speed_mps == pytest.approx(v_c, rel=1e-9)


def test_flying_away_the_drone_closes_only_once_it_has_turned() -> None:
    """Closing -3 m/s (away), turning at 10 m/s²: it closes from 0.3 s, 2 m/s at the 0.5 s
    window's end, held there until braking brings its speed to 2 at 0.6 s, then to 1 at 0.7 s."""
    c = _case(
        closing_mps=-3.0, command_closing_mps=-3.0, speed_mps=3.0, command_speed_mps=3.0,
        person_speed_mps=0.0, window_s=0.5,
    )  # fmt: skip
    r = reach(replace(c, gap_m=0.1))
    assert r.contact_time_s == pytest.approx(0.3 + math.sqrt(0.02), rel=1e-9)  # 5x² = 0.1
    assert r.contact_speed_mps == 3.0 and r.worst_closing_mps == pytest.approx(2.0)
    r = reach(replace(c, gap_m=0.3))
    assert r.contact_time_s == pytest.approx(0.55, rel=1e-9)
    assert r.contact_speed_mps == pytest.approx(2.5, rel=1e-9)
    r = reach(replace(c, gap_m=0.5))  # 2x - 5x² = 0.1 after 0.6 s
    x = (2.0 - math.sqrt(2.0)) / 10.0
    assert r.contact_time_s == pytest.approx(0.6 + x, rel=1e-9)
    assert r.contact_speed_mps == pytest.approx(2.0 - 10.0 * x, rel=1e-9)
    assert reach(replace(c, gap_m=0.56)).contact_time_s == math.inf  # 0.55 m by 0.7 s


def test_a_slow_turn_closes_from_when_it_has_turned() -> None:
    """Turning at 0.5 m/s² from -0.05 m/s: closing from 0.1 s (a kink below 1 m/s² of
    acceleration), 0.25·x² closed x s later; the drone is at its force cap at the window's
    end, so nothing after it counts."""
    c = _case(
        closing_mps=-0.05, command_closing_mps=-0.05, speed_mps=3.0, command_speed_mps=3.0,
        person_speed_mps=0.0, accel_mps2=0.5, window_s=0.4, force_cap_mps=3.0, gap_m=0.01,
    )  # fmt: skip
    r = reach(c)
    assert r.contact_time_s == pytest.approx(0.3, rel=1e-9)
    assert r.contact_speed_mps == 3.0
    assert reach(replace(c, gap_m=0.023)).contact_time_s == math.inf  # 0.0225 m in all


def test_a_slow_brake_is_held_to_the_closing_speed_until_its_speed_falls_below_it() -> None:
    """Closing at 4 of its 5 m/s, braking at 0.5 m/s² after the 0.1 s window to a 3.5 m/s force
    cap: the speed reaches the closing speed at 2.1 s (8.4 m closed) and the cap at 3.1 s;
    between the two the rate falls 4 -> 3.5."""
    c = _case(
        closing_mps=4.0, command_closing_mps=4.0, accel_mps2=0.0, decel_mps2=0.5,
        person_speed_mps=0.0, window_s=0.1, force_cap_mps=3.5, gap_m=8.6,
    )  # fmt: skip
    x = (4.0 - math.sqrt(16.0 - 0.2)) / 0.5  # 4x - x²/4 = 0.2
    r = reach(c)
    assert r.contact_time_s == pytest.approx(2.1 + x, rel=1e-9)
    assert r.contact_speed_mps == pytest.approx(4.0 - 0.5 * x, rel=1e-9)
    assert reach(replace(c, gap_m=8.0)).contact_time_s == pytest.approx(2.0, rel=1e-9)


def test_once_the_drone_is_at_its_force_cap_no_later_contact_counts() -> None:
    """Flying at 5 m/s straight at the person, a force cap of 4.5: 1 m closed in the 0.2 s
    window, braking at 10 m/s² to 4.5 m/s by 0.25 s (0.2375 m more); a contact later than that
    is at the force cap, not above it, so there is none to report."""
    c = _case(closing_mps=5.0, command_closing_mps=5.0, person_speed_mps=0.0, force_cap_mps=4.5)
    assert reach(replace(c, gap_m=0.9)).contact_time_s == pytest.approx(0.18)
    r = reach(replace(c, gap_m=1.2))  # 5x - 5x² = 0.2 after the window
    x = (5.0 - math.sqrt(25.0 - 4.0)) / 10.0
    assert r.contact_time_s == pytest.approx(0.2 + x, rel=1e-9)
    assert r.contact_speed_mps == pytest.approx(5.0 - 10.0 * x, rel=1e-9)
    r = reach(replace(c, gap_m=1.3))
    assert r.contact_time_s == math.inf and r.contact_speed_mps == 0.0


def test_a_contact_at_the_windows_end_is_at_the_drones_speed() -> None:
    """With a force cap above the drone's speed the window is all there is (t_end = w): a
    contact just at its end is at the drone's speed, not at the cap."""
    c = _case(closing_mps=5.0, command_closing_mps=5.0, person_speed_mps=0.0, force_cap_mps=6.0)
    r = reach(replace(c, gap_m=1.0))  # 5 m/s for 0.2 s
    assert r.contact_time_s == pytest.approx(0.2, rel=1e-12)
    assert r.contact_speed_mps == 5.0


def test_a_gap_already_closed_is_a_contact_now_at_full_speed() -> None:
    for gap in (0.0, -0.5):
        r = reach(_case(gap_m=gap, speed_mps=2.0, command_speed_mps=4.0, closing_mps=1.5))
        assert r.contact_time_s == 0.0 and r.contact_speed_mps == 4.0
        assert r.worst_closing_mps == 3.5  # min(4, 1.5 + 10 * 0.2)
    # touching now even with nothing closing (flying away, not turning, the person still)
    c = _case(gap_m=0.0, closing_mps=-1.0, command_closing_mps=-1.0, accel_mps2=0.0)
    r = reach(replace(c, person_speed_mps=0.0))
    assert r.contact_time_s == 0.0 and r.contact_speed_mps == 5.0


def test_worst_closing_is_the_larger_of_now_and_the_windows_end() -> None:
    # no acceleration: the closing speed stays at max(c0, u_c), within the speed
    r = reach(_case(closing_mps=3.0, command_closing_mps=-1.0, accel_mps2=0.0, gap_m=50.0))
    assert r.worst_closing_mps == 3.0 and r.contact_time_s == math.inf
    # the command closes faster than the drone now does
    r = reach(_case(closing_mps=-1.0, command_closing_mps=2.5, gap_m=50.0))
    assert r.worst_closing_mps == pytest.approx(4.5)
    # never faster than the drone flies
    r = reach(_case(closing_mps=4.9, command_closing_mps=4.9, gap_m=50.0))
    assert r.worst_closing_mps == 5.0


def _random_cases(n: int, seed: int) -> list[Case]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        speed, cmd_speed = rng.uniform(0.0, 8.0, 2)
        out.append(
            Case(
                gap_m=float(rng.uniform(-0.2, 3.0)),
                closing_mps=float(rng.uniform(-speed, speed)),
                speed_mps=float(speed),
                command_closing_mps=float(rng.uniform(-cmd_speed, cmd_speed)),
                command_speed_mps=float(cmd_speed),
                person_speed_mps=float(rng.choice([0.0, 1.6, rng.uniform(0.0, 2.0)])),
                # below 1 m/s² too, where the kinks of a slow turn or a slow brake lie far out
                accel_mps2=float(
                    rng.choice([0.0, 12.0, rng.uniform(1.0, 20.0), rng.uniform(0.05, 1.0)])
                ),
                decel_mps2=float(rng.choice([rng.uniform(3.0, 20.0), rng.uniform(0.3, 1.0)])),
                window_s=float(rng.choice([0.12, rng.uniform(0.01, 0.5)])),
                force_cap_mps=float(rng.uniform(0.0, 4.0)),
            )
        )
    return out


@pytest.mark.parametrize("c", _random_cases(120, seed=19))
def test_the_checker_agrees_with_integrating_its_assumptions(c: Case) -> None:
    t_ref, v_ref = reference(c)
    r = reach(c)
    if math.isinf(t_ref):
        assert r.contact_time_s == math.inf and r.contact_speed_mps == 0.0, r
        return
    assert r.contact_time_s == pytest.approx(t_ref, abs=2e-6), r
    assert r.contact_speed_mps == pytest.approx(v_ref, abs=1e-4), r


def test_the_random_cases_reach_every_piece() -> None:
    """The cases above are not all trivial: contacts in the window, while braking, none."""
    kinds = set()
    for c in _random_cases(120, seed=19):
        r = reach(c)
        if r.contact_time_s == 0.0:
            kinds.add("now")
        elif math.isinf(r.contact_time_s):
            kinds.add("none")
        elif r.contact_time_s <= c.window_s:
            kinds.add("window")
        else:
            kinds.add("braking")
    assert kinds == {"now", "none", "window", "braking"}


def test_solve_finds_the_root_of_a_linear_rate() -> None:
    # constant rate 2 over [1, 3]: 1 m takes 0.5 s
    assert _solve(1.0, 3.0, 2.0, 2.0, 1.0) == pytest.approx(1.5, rel=1e-12)
    # rising 1 -> 3 over [0, 2] (slope 1): x + x²/2 = 1.5 at x = 1.0 ... (-1 + sqrt(4)) / 1
    assert _solve(0.0, 2.0, 1.0, 3.0, 1.5) == pytest.approx(1.0, rel=1e-12)
    # falling 3 -> 1 over [0, 2] (slope -1): 3x - x²/2 = 2.5 at x = 1.0
    assert _solve(0.0, 2.0, 3.0, 1.0, 2.5) == pytest.approx(1.0, rel=1e-12)
    # clipped to the interval, both ends
    assert _solve(0.0, 2.0, 1.0, 3.0, 9.0) == 2.0
    assert _solve(5.0, 5.0, 0.0, 0.0, 1.0) == 5.0  # empty interval, zero rate
    assert _solve(4.0, 6.0, 0.0, 0.0, 1.0) == 6.0  # zero rate: at the end
    assert _solve(0.0, 1.0, 1.0, 1.0 + 1e-16, 0.25) == pytest.approx(0.25, rel=1e-12)


def test_the_limit_allows_only_rounding() -> None:
    def over(v: float, f: float) -> bool:
        return Reach(0.0, 0.0, v).over_limit(f)

    assert not over(1.0, 1.0)
    assert not over(1.0 * (1.0 + 1e-9) + 1e-12, 1.0)  # the slack itself
    assert not over(1.0 + 0.5e-9, 1.0)
    assert over(1.0 + 2e-9, 1.0)
    assert over(2.5 * (1.0 + 2e-9), 2.5)
    assert not over(0.5e-12, 0.0)
    assert over(2e-12, 0.0)
    assert not over(0.0, 0.0)


def test_the_case_of_a_drone_beside_a_person() -> None:
    # person's nearest point level with the drone (1.3 m, within 1.75 m): along (0.6, 0.8, 0)
    c = case_of(
        (0.0, 0.0, 1.3), (1.0, 2.0, 2.0), (-3.0, 0.0, 4.0), (3.0, 4.0, 0.0), 1.75, 0.2,
        0.5, 1.6, 12.0, 15.0, 0.12, 1.25,
    )  # fmt: skip
    assert c == Case(
        gap_m=pytest.approx(5.0 - 0.2 - 0.5, rel=1e-12),  # type: ignore[arg-type]
        closing_mps=pytest.approx(0.6 + 1.6, rel=1e-12),  # type: ignore[arg-type]
        speed_mps=3.0,
        command_closing_mps=pytest.approx(-1.8, rel=1e-12),  # type: ignore[arg-type]
        command_speed_mps=5.0,
        person_speed_mps=1.6,
        accel_mps2=12.0,
        decel_mps2=15.0,
        window_s=0.12,
        force_cap_mps=1.25,
    )


def test_the_case_of_a_drone_above_and_below_a_person() -> None:
    # above the head (z 1.75): r = (0, 4, -1.25); below the floor: r = (0, 4, 0.5)
    above = case_of(
        (0.0, 0.0, 3.0), (0.0, 0.0, -2.0), (0.0, 1.0, 0.0), (0.0, 4.0, 0.0), 1.75, 0.0,
        0.0, 0.0, 1.0, 1.0, 0.1, 1.0,
    )  # fmt: skip
    d = math.hypot(4.0, 1.25)
    assert above.gap_m == pytest.approx(d, rel=1e-12)
    assert above.closing_mps == pytest.approx(2.0 * 1.25 / d, rel=1e-12)
    assert above.command_closing_mps == pytest.approx(4.0 / d, rel=1e-12)
    below = case_of(
        (0.0, 0.0, -0.5), (0.0, 0.0, 2.0), (0.0, 1.0, 0.0), (0.0, 4.0, 0.0), 1.75, 0.0,
        0.0, 0.0, 1.0, 1.0, 0.1, 1.0,
    )  # fmt: skip
    d = math.hypot(4.0, 0.5)
    assert below.gap_m == pytest.approx(d, rel=1e-12)
    assert below.closing_mps == pytest.approx(2.0 * 0.5 / d, rel=1e-12)
    assert below.command_closing_mps == pytest.approx(4.0 / d, rel=1e-12)


def test_on_the_persons_axis_every_direction_is_towards_them() -> None:
    c = case_of(
        (3.0, 4.0, 1.0), (0.0, -3.0, 4.0), (2.0, 0.0, 0.0), (3.0, 4.0, 0.0), 1.75, 0.1,
        0.3, 1.6, 12.0, 15.0, 0.12, 1.0,
    )  # fmt: skip
    assert c.gap_m == pytest.approx(-0.4, rel=1e-12)
    assert c.closing_mps == 5.0 and c.speed_mps == 5.0
    assert c.command_closing_mps == 2.0 and c.command_speed_mps == 2.0


def test_the_case_of_a_drone_within_a_metre_of_a_person() -> None:
    c = case_of(
        (0.0, 0.0, 1.0), (1.5, 2.0, 0.0), (1.0, -3.0, 0.0), (0.0, 0.8, 0.0), 1.75, 0.1,
        0.3, 1.6, 12.0, 15.0, 0.12, 1.0,
    )  # fmt: skip
    assert c.gap_m == pytest.approx(0.4, rel=1e-12)
    assert c.closing_mps == pytest.approx(2.0, rel=1e-12) and c.speed_mps == 2.5
    assert c.command_closing_mps == pytest.approx(-3.0, rel=1e-12)
