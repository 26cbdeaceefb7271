"""Many instants stacked into one vectorized call give each instant's batch bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisor.core.capmodel import Timeouts
from supervisor.core.engine import decide_vectorized
from supervisor.core.inputs import Detections, Person
from supervisor.core.instants import Instant, decide_instants
from tests.core.test_scalar_equivalence import MODELS, NOW_NS, _assert_same, _scene


def _instants(rng: np.random.Generator, policy: str, count: int) -> list[Instant]:
    out = []
    for _ in range(count):
        fleet, det = _scene(rng, MODELS[policy])
        now = NOW_NS + int(rng.integers(0, 2 * 10**8))
        if rng.random() < 0.1:  # a non-finite person: that instant hovers, no other
            det.apply(Detections("cam-a", now, (Person("x", (math.nan, 0.0, 0.0)),)), now)
        n = len(fleet)
        rows = rng.integers(0, n, size=int(rng.integers(1, n + 2))).tolist()
        out.append(Instant(fleet.take(rows), det.snapshot(now), now))
    return out


@pytest.mark.parametrize("policy", sorted(MODELS))
def test_stacked_instants_match_one_call_each(policy: str) -> None:
    rng = np.random.default_rng(sum(map(ord, policy)) + 1)
    timeouts = Timeouts()
    for _ in range(12):
        instants = _instants(rng, policy, int(rng.integers(1, 40)))
        got = decide_instants(MODELS[policy], instants, timeouts)
        assert len(got) == len(instants)
        for inst, batch in zip(instants, got, strict=True):
            alone = decide_vectorized(
                MODELS[policy], inst.fleet, inst.persons, inst.now_ns, timeouts
            )
            _assert_same(batch, alone)


def test_instants_without_persons_or_sources_and_hovering_ones_mix() -> None:
    rng = np.random.default_rng(5)
    instants = _instants(rng, "built", 60)
    bindings = {
        b
        for batch in decide_instants(MODELS["built"], instants, Timeouts())
        for b in batch.binding.tolist()
    }
    assert 8 in bindings and {0, 2, 3} <= bindings  # a non-finite person's hover among caps


def test_an_empty_instant_is_refused() -> None:
    fleet, det = _scene(np.random.default_rng(1), MODELS["default"])
    empty = Instant(fleet.take([]), det.snapshot(NOW_NS), NOW_NS)
    with pytest.raises(ValueError, match="at least one row"):
        decide_instants(MODELS["default"], [empty], Timeouts())
