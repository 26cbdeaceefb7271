"""The ISO/TS 15066-style separation distance and its closed-form inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from supervisor.core.scalar import _separation
from supervisor.core.scalar_tables import VariantTables
from supervisor.core.separation import MAX_DISTANCE_M, separation_cap_mps, separation_distance_m


def test_paper_collaborative_radius_is_8_4_m() -> None:
    # Paper, Safety Governor Validation: a = 15 m/s², v = 8 m/s, 10 Hz detection (T_q = 0.1 s)
    # and C = 1.2 m: S = 8·0.1 + 1.5·64/15 + 1.2 = 0.8 + 6.4 + 1.2 = 8.4 m.
    s = separation_distance_m(8.0, 0.1, 15.0, 1.2)
    assert s == pytest.approx(8.4, abs=1e-9)


def test_inverse_of_paper_radius_is_cruise_speed() -> None:
    v = separation_cap_mps(np.array([8.4]), 0.1, 15.0, 1.2)
    assert v[0] == pytest.approx(8.0, rel=1e-9)


def test_inside_margin_is_zero_and_no_person_is_unbounded() -> None:
    v = separation_cap_mps(np.array([0.0, 1.2, 1.19, math.inf, math.nan]), 0.1, 15.0, 1.2)
    assert v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0
    assert math.isinf(v[3])
    assert v[4] == 0.0  # an unknown distance is never "no limit"


def test_human_approach_term_shrinks_the_cap() -> None:
    d = np.array([5.0])
    assert separation_cap_mps(d, 0.1, 15.0, 1.2, 1.6)[0] < separation_cap_mps(d, 0.1, 15.0, 1.2)[0]


@given(
    d=st.floats(0.0, 200.0),
    tq=st.floats(0.0, 1.0),
    a=st.floats(0.5, 50.0),
    c=st.floats(0.0, 5.0),
    vh=st.floats(0.0, 3.0),
)
def test_cap_fits_within_distance(d: float, tq: float, a: float, c: float, vh: float) -> None:
    v = float(separation_cap_mps(np.array([d]), tq, a, c, vh)[0])
    assert v >= 0.0
    if v > 0.0:
        assert float(separation_distance_m(v, tq, a, c, vh)) <= d * (1 + 1e-9) + 1e-9


@given(d1=st.floats(0.0, 100.0), d2=st.floats(0.0, 100.0), a=st.floats(1.0, 30.0))
def test_cap_never_falls_as_distance_grows(d1: float, d2: float, a: float) -> None:
    lo, hi = sorted((d1, d2))
    v = separation_cap_mps(np.array([lo, hi]), 0.1, a, 1.2, 1.6)
    assert v[0] <= v[1]


# Regression (issue 19): with T_q = 0, C = 0 and v_h = 0, which policies admit, a subnormal
# distance made b² - 4ac underflow to 0 and the root -2c / (b + sqrt(disc)) divide by zero:
# the cap next to a person was +inf.
EDGE_DISTANCES_M = [5e-324, 1e-320, 2.2250738585072014e-308, 1e-300, 1e-160, 1e-9, 0.0, -0.0]


@pytest.mark.parametrize("d", EDGE_DISTANCES_M)
@pytest.mark.parametrize("tq, c, vh", [(0.0, 0.0, 0.0), (1e-300, 0.0, 0.0), (0.1, 0.0, 0.0)])
def test_cap_next_to_a_person_is_finite_and_tiny(d: float, tq: float, c: float, vh: float) -> None:
    v = float(separation_cap_mps(np.array([d]), tq, 12.0, c, vh)[0])
    assert math.isfinite(v)
    assert 0.0 <= v < 1e-4
    if v > 0.0:
        assert float(separation_distance_m(v, tq, 12.0, c, vh)) <= d * (1 + 1e-9) + 1e-300


def _variant(tq: float, c: float, vh: float) -> VariantTables:
    return VariantTables(  # _separation reads the first three policy fields only
        zone_index=-1, latency_s=tq, margin_m=c, human_speed_mps=vh, fixed_region=0,
        band_margin_m=0.0, scale_by_height=False, band_bounds=[], speed_mps=[],
        extrapolated=[], non_monotonic=[],
    )  # fmt: skip


@pytest.mark.parametrize("d", [*EDGE_DISTANCES_M, 1.0, 8.4, 1e5, MAX_DISTANCE_M, 1e308, math.inf])
@pytest.mark.parametrize("tq, c, vh", [(0.0, 0.0, 0.0), (0.1, 1.2, 1.6), (1e-300, 0.0, 0.0)])
def test_scalar_path_gives_the_same_bits_at_the_edges(
    d: float, tq: float, c: float, vh: float
) -> None:
    vec = float(separation_cap_mps(np.array([d]), tq, 12.0, c, vh)[0])
    assert _separation(d, _variant(tq, c, vh), 12.0) == vec


def test_huge_distances_do_not_overflow_to_zero_or_nan() -> None:
    v = separation_cap_mps(np.array([1e308, MAX_DISTANCE_M, 1e5]), 0.0, 0.5, 0.0, 3.0)
    assert np.all(np.isfinite(v)) and np.all(v > 100.0)
    assert v[0] == v[1] >= v[2]


@given(
    d=st.floats(0.0, 1e12, allow_subnormal=True),
    tq=st.floats(0.0, 1.0, allow_subnormal=True),
    a=st.floats(0.5, 50.0),
    c=st.floats(0.0, 5.0, allow_subnormal=True),
    vh=st.floats(0.0, 3.0, allow_subnormal=True),
)
def test_cap_is_finite_for_every_finite_distance(
    d: float, tq: float, a: float, c: float, vh: float
) -> None:
    v = float(separation_cap_mps(np.array([d]), tq, a, c, vh)[0])
    assert math.isfinite(v) and v >= 0.0
    if v > 0.0 and d <= MAX_DISTANCE_M:
        assert float(separation_distance_m(v, tq, a, c, vh)) <= d * (1 + 1e-9) + 1e-300


def test_human_approach_speed_term_by_hand() -> None:
    """Found by mutation testing: no test set v_h > 0 in S(v). By hand: v = 2 m/s, T_q = 0.1 s,
    a = 4 m/s², C = 0.2 m, v_h = 1.6 m/s: 0.2 + 1.5 + 0.2 + 1.6 * (0.1 + 0.5) = 2.86 m."""
    s = separation_distance_m(2.0, 0.1, 4.0, 0.2, human_speed_mps=1.6)
    assert s == pytest.approx(2.86, abs=1e-12)
    cap = separation_cap_mps(np.array([2.86]), 0.1, 4.0, 0.2, human_speed_mps=1.6)
    assert cap[0] == pytest.approx(2.0, abs=1e-9)


def test_a_float32_distance_or_deceleration_is_solved_in_float64() -> None:
    """Found by mutation testing: the inputs' conversion to float64 was never exercised. A
    detector or table that hands over float32 values must get the cap of the same values in
    float64, bit for bit (float32 -> float64 is exact; solving in float32 is not)."""
    d64 = np.array([0.5, 1.3, 3.0, 8.4, 40.0], dtype=np.float32).astype(np.float64)
    a64 = np.full(5, 15.3)
    want = separation_cap_mps(d64, 0.1, a64, 1.2, 1.6)
    got_d = separation_cap_mps(d64.astype(np.float32), 0.1, a64, 1.2, 1.6)
    a32 = a64.astype(np.float32)
    got_a = separation_cap_mps(d64, 0.1, a32, 1.2, 1.6)
    want_a = separation_cap_mps(d64, 0.1, a32.astype(np.float64), 1.2, 1.6)
    assert got_d.dtype == np.float64 and got_a.dtype == np.float64
    assert got_d.tolist() == want.tolist()
    assert got_a.tolist() == want_a.tolist()


def test_a_drone_that_can_hardly_brake_gets_zero_without_overflow_warnings() -> None:
    """Found by mutation testing: the overflow guard of the solve was never reached. Profiles
    admit any deceleration above 0; at 1e-300 m/s² (v_h/a overflows) the cap is 0 near and far,
    and the solve raises no floating-point warning (pytest turns warnings into errors)."""
    v = separation_cap_mps(np.array([0.5, 30.0, MAX_DISTANCE_M]), 0.1, 1e-300, 1.2, 1.6)
    assert v.tolist() == [0.0, 0.0, 0.0]
