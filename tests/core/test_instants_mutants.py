"""Found by mutation testing (issue 19, item 7, fifth session): what `test_instants.py`'s random
scenes never reached in `supervisor/core/instants.py`.

- No scene had a zone choosing another separation model, so no stacked batch had a per-row
  `separation_model`: cutting an instant out of the stack could drop it (every row then read
  "speed") or hand every instant the whole stack's tuple, and no test saw it.
- The refusals' words (`decide_stacked` with nothing to decide, or an instant of no rows).
"""

from __future__ import annotations

import pytest

from profiles.models import Policy, PolicyOverrides, Zone
from supervisor.core.capmodel import Timeouts
from supervisor.core.engine import decide_vectorized
from supervisor.core.instants import Instant, decide_instants, decide_stacked
from tests.core.fleet_builders import NOW_NS, Scene, airframe, model
from tests.core.test_scalar_equivalence import _assert_same

FRAME = airframe().model_copy(update={"max_accel_mps2": 15.0})
HALL = Zone(
    id="hall",
    polygon_xy_m=((-20.0, -20.0), (20.0, -20.0), (20.0, 0.0), (-20.0, 0.0)),
    overrides=PolicyOverrides(separation="closing"),
)
ZONED = model(Policy(id="z", human_speed_mps=1.6, zones=(HALL,)), [FRAME])


def _instant(k: int, ys: list[float]) -> Instant:
    """Drones at the given y (y < 0: in the hall, under the closing model; else outside, under
    the speed model), all flying at 8 m/s along x past a person at the origin."""
    now = NOW_NS + 1_000_000 * k
    s = Scene(ZONED, len(ys))
    for i, y in enumerate(ys):
        s.pose(i, (0.5 * k, y, 1.3), stamp_ns=now)
        s.command(i, (8.0, 0.0, 0.0), stamp_ns=now)
    s.persons([(0.0, 0.0, 0.0)], stamp_ns=now)
    return Instant(s.fleet.copy(), s.det.snapshot(now), now)


def test_each_instant_keeps_its_own_rows_separation_models() -> None:
    instants = [_instant(0, [-4.0, 4.0]), _instant(1, [5.0]), _instant(2, [3.0, -3.0, -6.0])]
    got = decide_instants(ZONED, instants, Timeouts())
    expected = [
        ("closing", "speed"),
        ("speed",),
        ("speed", "closing", "closing"),
    ]
    for inst, batch, models in zip(instants, got, expected, strict=True):
        alone = decide_vectorized(ZONED, inst.fleet, inst.persons, inst.now_ns, Timeouts())
        assert alone.separation_model == models  # the scene is what it says
        assert batch.separation_model == models
        assert [r.separation_model for r in batch.rows()] == list(models)
        _assert_same(batch, alone)


def test_nothing_to_decide_is_refused_in_words() -> None:
    with pytest.raises(ValueError, match=r"^nothing to decide$"):
        decide_stacked(ZONED, [], Timeouts())
    assert decide_instants(ZONED, [], Timeouts()) == []


def test_an_instant_of_no_rows_is_refused_in_words() -> None:
    empty = _instant(0, [-4.0])
    empty = Instant(empty.fleet.take([]), empty.persons, empty.now_ns)
    with pytest.raises(ValueError, match=r"^every instant needs at least one row to decide$"):
        decide_stacked(ZONED, [_instant(1, [4.0]), empty], Timeouts())
