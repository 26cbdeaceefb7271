"""One trial through Stages 1–4, and a whole campaign: `process_trial`, `process_campaign`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from profiles.trials.errors import TrialError
from profiles.trials.force import lowpass, summed_force_n
from profiles.trials.impact import ContactWindow, contact_window, rectified_impulse_ns
from profiles.trials.manifest import Manifest, load_manifest
from profiles.trials.params import PipelineParams
from profiles.trials.trial_data import TrialData, load_trial
from profiles.trials.velocity import (
    KalmanTrack,
    accelerometer_acceleration_mps2,
    boundary_velocity,
    kalman_track,
    rangefinder_acceleration_mps2,
    reject_outliers,
)


@dataclass(frozen=True)
class TrialTrace:
    """The signals behind a result, for the plot report."""

    force_time_s: np.ndarray
    force_raw_n: np.ndarray  # summed, offset removed, unfiltered
    force_n: np.ndarray  # filtered
    range_time_s: np.ndarray
    distance_m: np.ndarray
    outlier: np.ndarray
    approach: KalmanTrack
    rebound: KalmanTrack  # in reverse time order
    window: ContactWindow
    approach_accel_mps2: float  # the distance's d'' in each window (friction), the filters' input
    rebound_accel_mps2: float


@dataclass(frozen=True)
class TrialResult:
    trial_id: str
    tilt_deg: float
    mass_kg: float
    speed_mps: float  # pre-impact speed v_i
    speed_sd_mps: float
    rebound_speed_mps: float  # v_r, at the end of contact
    contact_start_s: float  # seconds since the trigger
    duration_s: float  # Δt
    impulse_ns: float  # J, rectified
    f_max_n: float
    peak_time_s: float
    n_outliers: int
    range_sigma_m: float
    accel_delta_v_mps: float | None  # |∫a dt| over the contact, if an accelerometer is logged
    trace: TrialTrace

    @property
    def restitution(self) -> float:  # e = v_r / v_i
        return self.rebound_speed_mps / self.speed_mps

    @property
    def ec_i_j(self) -> float:  # impact kinetic energy
        return 0.5 * self.mass_kg * self.speed_mps**2

    @property
    def ec_r(self) -> float:  # E_r = (v_r / v_i)², a fraction (the paper prints %)
        return self.restitution**2

    @property
    def peak_to_average(self) -> float:  # F_max / (J / Δt)
        return self.f_max_n * self.duration_s / self.impulse_ns


def _segment(
    trial_id: str, what: str, t: np.ndarray, valid: np.ndarray, lo: float, hi: float, need: int
) -> np.ndarray:
    idx = np.flatnonzero((t >= lo) & (t < hi))
    n_ok = int(valid[idx].sum())
    if n_ok < need:
        raise TrialError(
            trial_id,
            f"only {n_ok} valid rangefinder samples in the {what} window "
            f"[{lo:.3f}, {hi:.3f}] s after the trigger (need {need}); check the alignment",
        )
    return idx


def process_trial(data: TrialData, mass_kg: float, params: PipelineParams) -> TrialResult:
    p, tid = params, data.trial_id
    ft = data.force_time_s
    raw = summed_force_n(data.force_channels_n, ft, p.baseline_window_s)
    force = lowpass(tid, raw, data.force_rate_hz, p.force_cutoff_hz, p.force_filter_order)
    quiet = ft < ft[0] + p.baseline_window_s
    level = max(p.contact_level_sigma * float(force[quiet].std()), p.min_contact_level_n)
    w = contact_window(tid, ft, force, p.force_onset_n, p.max_stage_gap_s, level)

    rt, dist = data.range_time_s, data.distance_m
    rej = reject_outliers(dist, p.median_window, p.outlier_sigma, p.min_range_sigma_m)
    valid = ~rej.outlier
    sigma = p.range_sigma_m if p.range_sigma_m is not None else rej.sigma_m
    a_span = (w.start_s - p.approach_window_s, w.start_s)
    a = _segment(tid, "approach", rt, valid, *a_span, p.min_segment_samples)
    lo = w.end_s + p.rebound_guard_s
    b_span = (lo, lo + p.rebound_window_s)
    b = _segment(tid, "rebound", rt, valid, *b_span, p.min_segment_samples)
    if data.accel_mps2 is not None:
        contact = (w.start_s, w.end_s)
        acc_a = accelerometer_acceleration_mps2(ft, data.accel_mps2, contact, a_span)
        acc_b = accelerometer_acceleration_mps2(ft, data.accel_mps2, contact, b_span)
    else:
        acc_a = rangefinder_acceleration_mps2(rt[a], dist[a], valid[a])
        acc_b = rangefinder_acceleration_mps2(rt[b], dist[b], valid[b])
    approach = kalman_track(rt[a], dist[a], valid[a], p.process_variance, sigma, acc_a)
    v_in, v_in_sd = boundary_velocity(approach, w.start_s, acc_a)
    if abs(v_in) <= p.min_impact_speed_mps:
        raise TrialError(
            tid,
            f"impact rejected: force exceeds {p.force_onset_n:g} N at t = {w.start_s:.4f} s "
            f"but the pre-impact speed is {abs(v_in):.3f} m/s, not above "
            f"{p.min_impact_speed_mps:g} m/s",
        )
    b = b[::-1]  # filter backwards in time: the estimate lands at the contact end
    rebound = kalman_track(rt[b], dist[b], valid[b], p.process_variance, sigma, acc_b)
    v_out, _ = boundary_velocity(rebound, w.end_s, acc_b)
    # Rebound moves opposite to the approach; a same-sign value is noise around a dead stop.
    rebound_speed = max(0.0, -v_out * float(np.sign(v_in)))

    sl = slice(w.first, w.stop)
    dv = None
    if data.accel_mps2 is not None:
        dv = abs(float(np.trapezoid(data.accel_mps2[sl], ft[sl])))
    return TrialResult(
        trial_id=tid,
        tilt_deg=data.tilt_deg,
        mass_kg=mass_kg,
        speed_mps=abs(v_in),
        speed_sd_mps=v_in_sd,
        rebound_speed_mps=rebound_speed,
        contact_start_s=w.start_s,
        duration_s=w.duration_s,
        impulse_ns=rectified_impulse_ns(ft, force, w),
        f_max_n=float(force[w.peak_index]),
        peak_time_s=float(ft[w.peak_index]),
        n_outliers=int(rej.outlier.sum()),
        range_sigma_m=sigma,
        accel_delta_v_mps=dv,
        trace=TrialTrace(ft, raw, force, rt, dist, rej.outlier, approach, rebound, w, acc_a, acc_b),
    )


@dataclass(frozen=True)
class Campaign:
    path: Path
    manifest: Manifest
    results: tuple[TrialResult, ...]
    skipped: tuple[TrialError, ...]
    params: PipelineParams


def process_campaign(
    path: Path | str, params: PipelineParams | None = None, skip_bad: bool = False
) -> Campaign:
    """All trials of a manifest, with `params` or else the manifest's ``[pipeline]`` table.
    A bad trial raises its `TrialError`, or with `skip_bad` is recorded in `skipped`."""
    path = Path(path)
    manifest = load_manifest(path)
    params = params or manifest.pipeline
    results, skipped = [], []
    for entry in manifest.trials:
        try:
            data = load_trial(manifest, entry, path.parent, params)
            results.append(process_trial(data, manifest.airframe.mass_kg, params))
        except TrialError as err:
            if not skip_bad:
                raise
            skipped.append(err)
    return Campaign(path, manifest, tuple(results), tuple(skipped), params)
