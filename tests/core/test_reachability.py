"""Proof by reachability: from a state its governor admits, no decision leaves a contact above
the force cap reachable (supervisor/core/reachability.py), for both separation models, over
random geometries; and the checker catches the closing model without its a·(T_q + P) term."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from profiles.models import AltitudeBands, Policy
from supervisor.core import closing
from supervisor.core.capmodel import CapModel
from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Pose
from supervisor.core.reachability import Reach, case_of, reach
from tests.core.fleet_builders import LEVEL, NOW_NS, Scene, airframe, model

ACCEL_MPS2 = 12.0  # not the deceleration: the checker must use each where it belongs
FRAME = airframe().model_copy(update={"max_accel_mps2": ACCEL_MPS2, "radius_m": 0.1})


def _policy(separation: str, **kw: object) -> Policy:
    return Policy(
        id=f"reach-{separation}",
        separation=separation,  # type: ignore[arg-type]
        human_speed_mps=1.6,
        region_selection=AltitudeBands(),
        **kw,  # type: ignore[arg-type]
    )


MODELS = {s: model(_policy(s), [FRAME]) for s in ("speed", "closing")}
SIGMA_M = 0.1


@dataclass(frozen=True)
class Example:
    drone_m: tuple[float, float, float]
    velocity_mps: tuple[float, float, float]
    command_mps: tuple[float, float, float]
    persons_m: tuple[tuple[float, float, float], ...]


def _decide(m: CapModel, ex: Example, velocity, command) -> DecisionBatch:
    """One drone at ex.drone_m flying at `velocity`, commanded `command`, ex's persons."""
    s = Scene(m, 1)
    s.fleet.apply_pose(Pose("d0", NOW_NS, ex.drone_m, LEVEL, _vec(velocity)), NOW_NS)
    s.command(0, command)
    s.persons(list(ex.persons_m), position_sigma_m=SIGMA_M)
    return s.decide()


def _vec(a) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def admitted_velocity(m: CapModel, ex: Example) -> tuple[float, float, float] | None:
    """A velocity the governor itself lets the drone fly at here (its invariant): the raw
    velocity limited from rest, kept only if the governor, seeing it, leaves it unchanged."""
    v1 = _vec(_decide(m, ex, (0.0, 0.0, 0.0), ex.velocity_mps).limited_velocity_mps[0])
    again = _vec(_decide(m, ex, v1, v1).limited_velocity_mps[0])
    if max(abs(a - b) for a, b in zip(again, v1, strict=True)) > 1e-9 * (1.0 + max(map(abs, v1))):
        return None
    return v1


def worst_reach(m: CapModel, ex: Example, v0) -> list[tuple[Reach, float]]:
    """Each person's reach and force cap after the governor's decision on ex.command_mps."""
    b = _decide(m, ex, v0, ex.command_mps)
    u = _vec(b.limited_velocity_mps[0])
    f = float(b.force_cap_mps[0])
    p = m.policy
    out = []
    for q in ex.persons_m:
        c = case_of(
            ex.drone_m, v0, u, q, m.regions.reference_height_m, SIGMA_M + FRAME.radius_m,
            p.margin_m, p.human_speed_mps, ACCEL_MPS2, FRAME.max_decel_mps2,
            p.response_latency_s + p.decision_period_s, f,
        )  # fmt: skip
        out.append((reach(c), f))
    return out


coord = st.floats(-12.0, 12.0, allow_nan=False)
speed = st.floats(-9.0, 9.0, allow_nan=False)
examples = st.builds(
    Example,
    drone_m=st.tuples(coord, coord, st.floats(0.3, 2.5)),
    velocity_mps=st.tuples(speed, speed, st.floats(-2.0, 2.0)),
    command_mps=st.tuples(speed, speed, st.floats(-2.0, 2.0)),
    persons_m=st.lists(st.tuples(coord, coord, st.just(0.0)), min_size=1, max_size=3).map(tuple),
)
SETTINGS = settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


@pytest.mark.parametrize("separation", ["speed", "closing"])
@SETTINGS
@given(ex=examples)
# a subnormal closing component once overflowed the rescale's division (found by Hypothesis)
@example(ex=Example((0.0, 2.0, 1.5), (0.0, 2.2250738585e-313, 1.0), (0.0, 0.0, 0.0), ((0, 0, 0),)))
def test_no_over_limit_contact_is_reachable(separation: str, ex: Example) -> None:
    m = MODELS[separation]
    v0 = admitted_velocity(m, ex)
    assume(v0 is not None)
    assert v0 is not None
    for r, f in worst_reach(m, ex, v0):
        assert not r.over_limit(f), (r, f)


def _random_examples(n: int, seed: int) -> list[Example]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(1, 4))
        out.append(
            Example(
                drone_m=(*map(float, rng.uniform(-12, 12, 2)), float(rng.uniform(0.3, 2.5))),
                velocity_mps=tuple(map(float, rng.uniform(-9, 9, 3) * [1, 1, 0.2])),  # type: ignore[arg-type]
                command_mps=tuple(map(float, rng.uniform(-9, 9, 3) * [1, 1, 0.2])),  # type: ignore[arg-type]
                persons_m=tuple((*map(float, rng.uniform(-12, 12, 2)), 0.0) for _ in range(k)),  # type: ignore[misc]
            )
        )
    return out


def count_violations(m: CapModel, examples_: list[Example]) -> tuple[int, int]:
    """(admitted examples, examples with a reachable over-limit contact)."""
    admitted = bad = 0
    for ex in examples_:
        v0 = admitted_velocity(m, ex)
        if v0 is None:
            continue
        admitted += 1
        if any(r.over_limit(f) for r, f in worst_reach(m, ex, v0)):
            bad += 1
    return admitted, bad


SAMPLE = _random_examples(400, seed=16)


def test_the_sample_is_admitted_and_clean() -> None:
    for separation in ("speed", "closing"):
        admitted, bad = count_violations(MODELS[separation], SAMPLE)
        assert admitted >= 200, (separation, admitted)
        assert bad == 0, (separation, bad)


def test_dropping_the_growth_term_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The mutation the issue names: without a·(T_q + P) the closing model admits commands
    from which an over-limit contact is reachable, and the checker finds them."""
    monkeypatch.setattr(closing, "growth_mps", lambda accel, window: np.zeros_like(accel))
    mutated = model(_policy("closing"), [FRAME])
    admitted, bad = count_violations(mutated, SAMPLE)
    assert bad > 0, admitted


def test_checker_sees_a_head_on_contact() -> None:
    """The checker itself can fail: a drone at 6 m/s 2 m from a person, not slowed."""
    c = case_of(
        (0.0, 0.0, 1.3), (6.0, 0.0, 0.0), (6.0, 0.0, 0.0), (2.0, 0.0, 0.0), 1.75, 0.0,
        0.5, 1.6, 12.0, 15.0, 0.12, 1.0,
    )  # fmt: skip
    r = reach(c)
    assert r.over_limit(1.0)
    assert r.contact_speed_mps == pytest.approx(6.0 - 15.0 * (r.contact_time_s - 0.12), rel=1e-9)
    assert math.isfinite(r.contact_time_s)
