"""Unit checks of the stages on hand-made signals: window, rectification, Kalman, filter."""

from __future__ import annotations

import numpy as np
import pytest

from profiles.trials.errors import TrialError
from profiles.trials.force import lowpass
from profiles.trials.impact import contact_window, rectified_impulse_ns
from profiles.trials.velocity import (
    accelerometer_acceleration_mps2,
    boundary_velocity,
    kalman_track,
    rangefinder_acceleration_mps2,
)

FS = 6250.0


def _three_stages() -> tuple[np.ndarray, np.ndarray]:
    """Half-sine lobes 9 ms wide on [10, 19], [21, 30], [32, 41] ms; in each 2 ms gap the
    plate swings to −5 N (a cosine dip 1.6 ms wide) while the drone is still in contact."""
    t = np.arange(0.0, 0.06, 1 / FS)
    f = np.zeros_like(t)
    for lo, amp in ((0.010, 30.0), (0.021, 100.0), (0.032, 40.0)):
        m = (t >= lo) & (t < lo + 0.009)
        f[m] += amp * np.sin(np.pi * (t[m] - lo) / 0.009)
    for j in (0.020, 0.031):
        m = np.abs(t - j) < 0.0008
        f[m] -= 5.0 * np.cos(np.pi * (t[m] - j) / 0.0016)
    return t, f


def test_stages_are_one_contact_and_negative_dips_are_rectified() -> None:
    t, f = _three_stages()
    w = contact_window("x", t, f, 6.0, 0.008)
    assert w.start_s == pytest.approx(0.010, abs=2e-4)
    assert w.end_s == pytest.approx(0.041, abs=2e-4)
    j = rectified_impulse_ns(t, f, w)
    expect = (30 + 100 + 40) * 0.009 * 2 / np.pi
    assert j == pytest.approx(expect, rel=5e-3)
    plain = float(np.trapezoid(f[w.first : w.stop], t[w.first : w.stop]))
    dips = 2 * 5.0 * 0.0016 * 2 / np.pi
    assert j - plain == pytest.approx(dips, rel=0.05)  # rectification removed exactly the dips


def test_a_short_stage_gap_splits_the_contact() -> None:
    t, f = _three_stages()
    w = contact_window("x", t, f, 6.0, 0.0005)
    assert w.end_s < 0.0195


def test_window_errors_name_the_trial() -> None:
    t = np.arange(0.0, 0.05, 1 / FS)
    with pytest.raises(TrialError, match=r"trial 'quiet': no impact detected.*0\.00 N"):
        contact_window("quiet", t, np.zeros_like(t), 6.0, 0.008)
    f = np.full_like(t, 10.0)
    with pytest.raises(TrialError, match=r"trial 'on': the force record starts during contact"):
        contact_window("on", t, f, 6.0, 0.008)


def test_kalman_lands_on_the_boundary_speeds_with_the_windows_acceleration() -> None:
    """σ_s = 0.01 makes the filter near constant-velocity: without the acceleration input it
    returns the window's mean velocity (a decelerating track biases it by a·T/2). With the
    constant acceleration as input, forwards it lands on the speed at the segment's end,
    backwards on the speed at its start, and extrapolates to a boundary outside it."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 0.1, 1e-3)
    d = 1.0 + 3.0 * t - 0.5 * 2.0 * t**2 + 0.002 * rng.standard_normal(t.size)
    ok = np.ones(t.size, dtype=bool)
    fwd, sd = boundary_velocity(kalman_track(t, d, ok, 0.01, 0.002), t[-1], 0.0)
    bwd, _ = boundary_velocity(kalman_track(t[::-1], d[::-1], ok, 0.01, 0.002), t[0], 0.0)
    assert fwd == pytest.approx(2.9, abs=0.03) and bwd == pytest.approx(2.9, abs=0.03)
    assert 0.0 < sd < 0.05
    a = rangefinder_acceleration_mps2(t, d, ok)
    assert a == pytest.approx(-2.0, abs=1.0)  # the curvature, noisy over 0.1 s at 2 mm
    exact = -2.0
    fwd, _ = boundary_velocity(kalman_track(t, d, ok, 0.01, 0.002, exact), 0.1, exact)
    bwd, _ = boundary_velocity(kalman_track(t[::-1], d[::-1], ok, 0.01, 0.002, exact), 0.0, exact)
    assert fwd == pytest.approx(3.0 - 2.0 * 0.1, abs=0.02)
    assert bwd == pytest.approx(3.0, abs=0.02)


def test_accelerometer_is_oriented_by_the_contact() -> None:
    """The distance's d'' is positive through the impact, whichever way the axis points."""
    t = np.arange(0.0, 0.3, 1 / FS)
    contact = (0.1, 0.13)
    d2 = np.where((t >= 0.1) & (t <= 0.13), 150.0, np.where(t < 0.1, 0.2, -0.2))
    for axis in (+1.0, -1.0):
        acc = axis * d2
        before = accelerometer_acceleration_mps2(t, acc, contact, (0.0, 0.1))
        after = accelerometer_acceleration_mps2(t, acc, contact, (0.135, 0.285))
        assert before == pytest.approx(0.2) and after == pytest.approx(-0.2)


def test_butterworth_is_zero_phase() -> None:
    t = np.arange(0.0, 0.1, 1 / FS)
    f = 100.0 * np.exp(-(((t - 0.05) / 0.004) ** 2))
    g = lowpass("x", f, FS, 1000.0, 4)
    assert t[np.argmax(g)] == pytest.approx(0.05, abs=1 / FS)
    assert g.max() == pytest.approx(100.0, rel=1e-3)
    with pytest.raises(TrialError, match="Nyquist"):
        lowpass("x", f, 1500.0, 1000.0, 4)
