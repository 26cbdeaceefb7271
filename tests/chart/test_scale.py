"""profiles.chart.scale: extents, ticks over awkward ranges, the colour ramp."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from profiles.chart.scale import UNDEFINED_COLOUR, extent, ramp_colour, ticks, widen


@pytest.mark.parametrize(
    ("lo", "hi", "expected"),
    [
        (0.0, 1.0, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]),
        (0.0, 0.3, [0.0, 0.1, 0.2, 0.3]),  # 0.3 kept although 3 × 0.1 > 0.3 in floating point
        (-0.3, 0.3, [-0.2, 0.0, 0.2]),  # zero is exactly 0, not 5.55e-17
        (-17.0, -3.0, [-15.0, -10.0, -5.0]),
        (0.0013, 0.0047, [0.002, 0.003, 0.004]),
        (1e9, 1e9 + 7.0, [1e9, 1e9 + 2, 1e9 + 4, 1e9 + 6]),
        (0.0, 12.2, [0.0, 5.0, 10.0]),
    ],
)
def test_round_ticks(lo: float, hi: float, expected: list[float]) -> None:
    assert ticks(lo, hi) == expected


def test_ticks_of_degenerate_reversed_and_undefined_ranges() -> None:
    assert ticks(2.5, 2.5) == [2.5]
    assert ticks(1.0, 0.0) == ticks(0.0, 1.0)
    assert ticks(math.nan, 1.0) == []
    assert ticks(0.0, math.inf) == []
    assert ticks(-1e308, 1e308) == [-1e308, 1e308]  # the span overflows


@given(st.floats(-1e3, 1e3), st.floats(1e-3, 1e6))
def test_ticks_are_few_evenly_spaced_round_and_inside_the_range(lo: float, span: float) -> None:
    hi = lo + span
    ts = ticks(lo, hi)
    assert 2 <= len(ts) <= 6
    tol = 1e-9 * max(abs(lo), abs(hi), 1.0)
    assert lo - tol <= ts[0] and ts[-1] <= hi + tol
    step = ts[1] - ts[0]
    assert all(math.isclose(b - a, step, rel_tol=1e-6) for a, b in itertools.pairwise(ts))
    assert f"{step:.3e}"[:5] in {"1.000", "2.000", "5.000"}


def test_extent_skips_values_that_are_not_finite() -> None:
    assert extent([3.0, math.nan, -1.0], [math.inf, 2.0]) == (-1.0, 3.0)
    assert extent([0.0, 10.0], pad=0.05) == (-0.5, 10.5)
    assert extent([4.0], pad=0.25) == (3.0, 5.0)  # a single value: pad of its magnitude
    assert extent() == extent([], [math.nan]) == (0.0, 1.0)


def test_widen_gives_a_usable_range() -> None:
    assert widen(0.0, 2.0) == (0.0, 2.0)
    assert widen(2.0, 0.0) == (0.0, 2.0)
    assert widen(3.0, 3.0) == (2.5, 3.5)
    assert widen(math.nan, 1.0) == (0.0, 1.0)


def test_ramp_colour_ends_clamps_and_greys_the_undefined() -> None:
    assert ramp_colour(0.0, 8.0) == "#440154"
    assert ramp_colour(8.0, 8.0) == "#fde725"
    assert ramp_colour(-1.0, 8.0) == "#440154" and ramp_colour(99.0, 8.0) == "#fde725"
    assert ramp_colour(4.0, 8.0) == "#21918c"
    assert ramp_colour(math.nan, 8.0) == UNDEFINED_COLOUR
    assert ramp_colour(1.0, 0.0) == UNDEFINED_COLOUR
    assert ramp_colour(1.0, math.inf) == UNDEFINED_COLOUR
