"""The report's series stay bounded whatever the log's length, and a folded series keeps, for
each of its time buckets, the extremes the plots must show."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

import replay.audit.series as series_mod
from profiles.chart.svg import MAX_POINTS as CHART_MAX_POINTS
from replay.audit.series import Series


def _feed(n: int, seed: int, monotone: bool = True) -> tuple[Series, list[tuple[float, ...]]]:
    rng = random.Random(seed)
    s, rows, t = Series(), [], 1_000_000_000
    for _ in range(n):
        t += rng.choice([20_000_000, 20_000_000, 13_000_000, 0, 250_000_000])
        if not monotone and rng.random() < 0.05:
            t -= 30_000_000  # a decision stamped before the one logged ahead of it
        x, y = rng.uniform(0, 40), rng.uniform(0, 20)
        speed = math.nan if rng.random() < 0.03 else rng.uniform(0, 3)  # no pose yet: NaN
        s.latest_pose["d0"] = (x, y, speed)
        cap, out = rng.uniform(0, 3), rng.uniform(0, 3)
        dist = math.inf if rng.random() < 0.2 else rng.uniform(0.1, 30)  # nobody seen: inf
        s.on_row("d0", t, cap, out, dist)
        rows.append((t, speed, cap, out, dist, x, y))
    return s, rows


def test_a_short_series_is_drawn_whole() -> None:
    s, rows = _feed(500, 1)
    p = s.drones["d0"].plotted()
    assert p.width_ns == 0 and p.line_t_ns == [r[0] for r in rows]
    assert p.cap_mps == [r[2] for r in rows] and p.distance_m == [r[4] for r in rows]
    assert p.xy_speed_mps == p.speed_mps and p.x_m == [r[5] for r in rows]


@pytest.mark.parametrize(("seed", "monotone"), [(2, True), (3, True), (4, False)])
def test_a_folded_series_keeps_every_buckets_extremes(
    monkeypatch: pytest.MonkeyPatch, seed: int, monotone: bool
) -> None:
    monkeypatch.setattr(series_mod, "BUFFER_ROWS", 300)
    monkeypatch.setattr(series_mod, "MAX_POINTS", 128)
    s, rows = _feed(20_000, seed, monotone)
    d = s.drones["d0"]
    assert len(d.t_ns) < 300 and d.rows == 20_000  # never more than a buffer waits
    p = d.plotted()
    w, t0 = p.width_ns, d.first_ns
    assert w > 0 and t0 is not None
    groups: dict[int, list[tuple[float, ...]]] = {}
    for r in rows:
        groups.setdefault((int(r[0]) - t0) // w, []).append(r)
    keys = sorted(groups)
    assert 64 < len(keys) <= 128 and len(p.point_t_ns) == len(keys)
    for k, key in enumerate(keys):
        g = groups[key]
        ts = [int(r[0]) for r in g]
        assert p.point_t_ns[k] == min(ts) + (max(ts) - min(ts)) // 2
        for col, name in ((1, "speed_mps"), (2, "cap_mps"), (3, "output_mps")):
            vals = [r[col] for r in g if not math.isnan(r[col])]
            lo, hi = getattr(p, name)[2 * k], getattr(p, name)[2 * k + 1]
            if vals:
                assert (lo, hi) == (min(vals), max(vals)), (name, k)
            else:
                assert math.isnan(lo) and math.isnan(hi)
        near = min(g, key=lambda r: r[4])
        assert p.distance_m[k] == near[4]
        if math.isfinite(near[4]):  # the speed at the closest approach
            assert np.array_equal([p.distance_speed_mps[k]], [near[1]], equal_nan=True)
        fast = [r for r in g if not math.isnan(r[1])]
        if fast:  # where it flew fastest
            top = max(fast, key=lambda r: r[1])
            assert (p.x_m[k], p.y_m[k], p.xy_speed_mps[k]) == (top[5], top[6], top[1])


def test_a_spike_survives_in_a_series_too_long_to_draw_row_by_row() -> None:
    """A chart thins a line longer than it draws by striding; a folded series never is."""
    s = Series()
    s.latest_pose["d0"] = (1.0, 2.0, 0.5)
    for k in range(3000):  # fewer than a buffer: folded when plotted
        s.on_row("d0", k * 20_000_000, 1.0, 9.0 if k == 1001 else 0.5, 3.0)
    p = s.drones["d0"].plotted()
    assert p.width_ns > 0 and max(p.output_mps) == 9.0
    for line in (p.line_t_ns, p.cap_mps, p.output_mps, p.speed_mps, p.point_t_ns, p.x_m):
        assert len(line) <= CHART_MAX_POINTS


def test_an_hour_at_50_hz_stays_within_its_bounds() -> None:
    s = Series()
    s.latest_pose["d0"] = (1.0, 2.0, 0.5)
    for k in range(180_000):
        s.on_row("d0", k * 20_000_000, 1.0 + (k % 7) / 10, 0.5, 3.0)
    d = s.drones["d0"]
    p = d.plotted()
    assert len(d.t_ns) == 0 and len(p.point_t_ns) <= series_mod.MAX_POINTS
    assert max(p.cap_mps) == pytest.approx(1.6) and min(p.cap_mps) == pytest.approx(1.0)
