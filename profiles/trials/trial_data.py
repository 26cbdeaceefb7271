"""Reading one trial: CSVs -> SI arrays on the trigger-aligned clock, with Stage 1 validation.

Checks, each failing with a `TrialError` naming the trial and the file: required columns,
strictly increasing time, sample rate within `rate_tolerance` of the manifest's, a trigger,
and clipped (saturated) load-cell channels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from profiles.trials.align import aligned, rising_edge_s
from profiles.trials.errors import TrialError
from profiles.trials.manifest import (
    ACCEL_UNITS,
    DISTANCE_UNITS,
    FORCE_UNITS,
    TIME_UNITS,
    Manifest,
    TrialEntry,
)
from profiles.trials.params import PipelineParams


@dataclass(frozen=True)
class TrialData:
    """One trial in SI units, both streams in seconds since the trigger."""

    trial_id: str
    tilt_deg: float
    force_time_s: np.ndarray  # (N,)
    force_channels_n: np.ndarray  # (C, N), one row per load cell
    channel_names: tuple[str, ...]
    accel_mps2: np.ndarray | None  # (N,) or None
    range_time_s: np.ndarray  # (M,)
    distance_m: np.ndarray  # (M,) drone-to-wall distance, decreasing on approach
    force_rate_hz: float
    range_rate_hz: float


def read_csv(trial_id: str, path: Path) -> dict[str, np.ndarray]:
    """A headed numeric CSV as {column name: float64 array}."""
    try:
        with path.open() as fh:
            header = [h.strip() for h in fh.readline().strip().split(",")]
            body = np.loadtxt(fh, delimiter=",", ndmin=2, dtype=np.float64)
    except (OSError, ValueError) as err:
        raise TrialError(trial_id, f"cannot read {path}: {err}") from None
    if body.shape[0] < 2 or body.shape[1] != len(header):
        raise TrialError(
            trial_id,
            f"{path}: {body.shape[0]} rows of {body.shape[1]} values for {len(header)} "
            "header columns; need a header line and at least 2 rows",
        )
    return {name: body[:, i] for i, name in enumerate(header)}


def _column(trial_id: str, path: Path, table: dict[str, np.ndarray], name: str) -> np.ndarray:
    if name not in table:
        raise TrialError(trial_id, f"{path}: no column {name!r} (columns: {sorted(table)})")
    return table[name]


def check_rate(
    trial_id: str, path: Path, time_s: np.ndarray, field: str, declared_hz: float, tolerance: float
) -> float:
    dt = np.diff(time_s)
    if not np.all(dt > 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise TrialError(trial_id, f"{path}: time is not strictly increasing at row {k + 2}")
    rate = 1.0 / float(np.median(dt))
    if abs(rate / declared_hz - 1.0) > tolerance:
        raise TrialError(
            trial_id,
            f"{path}: sampled at {rate:.1f} Hz but the manifest declares "
            f"sensors.{field} = {declared_hz:g} Hz (tolerance ±{tolerance:.1%}); mismatched "
            "sample rates",
        )
    return rate


def longest_run(mask: np.ndarray) -> tuple[int, int]:
    """(length, start index) of the longest run of True in a boolean array."""
    if not mask.any():
        return 0, 0
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(ends - starts))
    return int(ends[k] - starts[k]), int(starts[k])


def check_clipping(
    trial_id: str,
    names: tuple[str, ...],
    time_s: np.ndarray,
    channels_n: np.ndarray,
    full_scale_n: float | None,
    params: PipelineParams,
) -> None:
    """A saturated load cell flattens at its extreme: refuse it, the peak would be wrong."""
    for name, x in zip(names, channels_n, strict=True):
        for sign in (1.0, -1.0):
            y = sign * x
            top = float(y.max())
            if full_scale_n is not None:
                at_top = y >= params.clip_fraction * full_scale_n
                if at_top.any():
                    k = int(np.flatnonzero(at_top)[0])
                    raise TrialError(
                        trial_id,
                        f"load cell {name!r} is clipped: reaches {sign * top:.1f} N, "
                        f"at or beyond its full scale {full_scale_n:g} N, at t = "
                        f"{time_s[k]:.4f} s; peak force and impulse would be underestimated",
                    )
            run, start = longest_run(y >= top - 1e-9 * max(1.0, abs(top)))
            if run >= params.clip_run_samples and top > params.force_onset_n:
                raise TrialError(
                    trial_id,
                    f"load cell {name!r} is clipped: {run} consecutive samples flat "
                    f"at {sign * top:.2f} N from t = {time_s[start]:.4f} s (saturated sensor); "
                    "peak force and impulse would be underestimated",
                )


def _trigger(
    trial_id: str,
    path: Path,
    table: dict[str, np.ndarray],
    time_s: np.ndarray,
    given_s: float | None,
    column: str,
    time_scale: float,
    level_v: float,
) -> float:
    if given_s is not None:
        return given_s * time_scale
    if column not in table:
        raise TrialError(
            trial_id,
            f"{path}: no trigger: neither a {column!r} column nor a trigger time in the manifest",
        )
    edge = rising_edge_s(time_s, table[column], level_v)
    if edge is None:
        raise TrialError(trial_id, f"{path}: column {column!r} never rises through {level_v} V")
    return edge


def load_trial(
    manifest: Manifest, entry: TrialEntry, base_dir: Path, params: PipelineParams
) -> TrialData:
    s, u = manifest.sensors, manifest.units
    t_scale = TIME_UNITS[u.time]
    f_path, r_path = base_dir / entry.force_csv, base_dir / entry.range_csv
    ftab = read_csv(entry.id, f_path)
    ft = _column(entry.id, f_path, ftab, s.time_column) * t_scale
    f_rate = check_rate(
        entry.id, f_path, ft, "force_rate_hz", s.force_rate_hz, params.rate_tolerance
    )
    channels = np.vstack([_column(entry.id, f_path, ftab, c) for c in s.force_columns])
    channels = channels * FORCE_UNITS[u.force]
    check_clipping(entry.id, s.force_columns, ft, channels, s.load_cell_full_scale_n, params)
    accel = None
    if s.accel_column is not None:
        accel = _column(entry.id, f_path, ftab, s.accel_column) * ACCEL_UNITS[u.acceleration]
    f_trig = _trigger(
        entry.id,
        f_path,
        ftab,
        ft,
        entry.trigger_force_s,
        s.trigger_column,
        t_scale,
        params.trigger_level_v,
    )

    rtab = read_csv(entry.id, r_path)
    rt = _column(entry.id, r_path, rtab, s.time_column) * t_scale
    r_rate = check_rate(
        entry.id, r_path, rt, "range_rate_hz", s.range_rate_hz, params.rate_tolerance
    )
    dist = _column(entry.id, r_path, rtab, s.distance_column) * DISTANCE_UNITS[u.distance]
    r_trig = _trigger(
        entry.id,
        r_path,
        rtab,
        rt,
        entry.trigger_range_s,
        s.trigger_column,
        t_scale,
        params.trigger_level_v,
    )
    return TrialData(
        trial_id=entry.id,
        tilt_deg=manifest.trial_tilt_deg(entry),
        force_time_s=aligned(ft, f_trig),
        force_channels_n=channels,
        channel_names=s.force_columns,
        accel_mps2=accel,
        range_time_s=aligned(rt, r_trig),
        distance_m=dist,
        force_rate_hz=f_rate,
        range_rate_hz=r_rate,
    )
