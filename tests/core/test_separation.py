"""The ISO/TS 15066-style separation distance and its closed-form inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from supervisor.core.separation import separation_cap_mps, separation_distance_m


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
