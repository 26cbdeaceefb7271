"""Synthetic impact-trial campaigns from known parameters: the paper's five table rows, or your own.

Per trial the truth is drawn around a row (normal, one table SD, truncated at ±2 SD):
EC_i -> impact speed v = sqrt(2·EC_i/m); EC_r -> restitution e = sqrt(EC_r); F_max; Δt.
The impulse is then the rigid-body momentum change J = m·v·(1 + e) (`pulse.contact_force`
builds a pulse with exactly that J, F_max and Δt). Draws keep J / (F_max·Δt) <= 0.6, within
the half-sine family's reach.

The trial's kinematics are integrated from that force, so the rangefinder agrees with the
load cells: launch at `launch_accel_mps2`, a coast of `coast_s` with rail friction, contact
(velocity v − ∫F⁺dt/m, ending at −e·v), then the rebound slowing by friction. Recorded:
three load cells (shares of the force, zero offsets, noise), an accelerometer, a TTL trigger
column on the force clock; the rangefinder at 1000 Hz on another clock, with noise, 1 mm
quantization and outliers (jumps and dropouts to 0); its trigger time goes in the manifest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w
from pydantic import BaseModel, ConfigDict, Field

from profiles.trials.manifest import FORMAT
from profiles.trials.paper_rows import ROWS, SynthRow
from profiles.trials.pulse import contact_force


class SynthNoise(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    force_rate_hz: float = 6250.0
    range_rate_hz: float = 1000.0
    force_noise_n: float = Field(default=0.3, description="per load cell, white")
    force_offset_n: float = Field(default=0.5, description="per-cell zero offset, uniform ±")
    range_sigma_m: float = 0.002
    range_quantum_m: float = 0.001
    outlier_fraction: float = 0.01
    accel_noise_mps2: float = 0.5
    ring_fraction: float = 0.12
    ring_hz: float = 700.0
    ring_tau_s: float = 0.0015
    n_stages: int = 3
    launch_accel_mps2: float = 15.0
    coast_s: float = 0.15
    friction_mps2: float = 0.2
    record_after_s: float = 0.3


@dataclass(frozen=True)
class TrialTruth:
    trial_id: str
    speed_mps: float
    restitution: float
    f_max_n: float
    duration_s: float
    impulse_ns: float
    contact_start_s: float  # since the trigger
    outlier_indices: list[int] = field(default_factory=list)

    @property
    def rebound_speed_mps(self) -> float:
        return self.restitution * self.speed_mps

    @property
    def ec_r(self) -> float:
        return self.restitution**2


def draw_truth(
    rng: np.random.Generator, row: SynthRow, trial_id: str, spread: float = 1.0
) -> TrialTruth:
    def draw(mean: float, sd: float) -> float:
        return mean + spread * sd * float(np.clip(rng.standard_normal(), -2.0, 2.0))

    v = math.sqrt(2.0 * draw(row.ec_i_j, row.ec_i_sd_j) / row.mass_kg)
    e = math.sqrt(min(max(draw(row.ec_r, row.ec_r_sd), 0.0), 0.95))
    dt = max(draw(row.duration_s, row.duration_sd_s), 0.3 * row.duration_s)
    j = row.mass_kg * v * (1.0 + e)
    f = max(draw(row.f_max_n, row.f_max_sd_n), j / (0.6 * dt))
    return TrialTruth(trial_id, v, e, f, dt, j, 0.0)


def _distance(t: np.ndarray, u: np.ndarray, t_c: float, d_c: float) -> np.ndarray:
    """Distance to the wall from the approach velocity u(t), with d(t_c) = d_c."""
    x = np.concatenate(([0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(t))))
    return d_c - (x - np.interp(t_c, t, x))


def synth_trial(
    rng: np.random.Generator, truth: TrialTruth, mass_kg: float, noise: SynthNoise
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float, TrialTruth]:
    """(force table, range table, range-clock trigger time, truth with contact time)."""
    n = noise
    v, a_f = truth.speed_mps, n.friction_mps2
    t_launch = 0.02
    v_release = v + a_f * n.coast_s
    t_c = t_launch + v_release / n.launch_accel_mps2 + n.coast_s
    t_c += float(rng.uniform(0.0, 1.0 / n.force_rate_hz))  # contact between samples
    t = np.arange(-0.05, t_c + n.record_after_s, 1.0 / n.force_rate_hz)
    tr = t - t_c
    s = contact_force(
        tr,
        truth.f_max_n,
        truth.impulse_ns,
        truth.duration_s,
        n.n_stages,
        n.ring_fraction,
        n.ring_hz,
        n.ring_tau_s,
    )
    inside = (tr >= 0.0) & (tr <= truth.duration_s)
    push = np.where(inside, np.maximum(s, 0.0), 0.0)
    impulse = np.concatenate(([0.0], np.cumsum(0.5 * (push[1:] + push[:-1]) * np.diff(t))))
    t_rel = t_launch + v_release / n.launch_accel_mps2
    v_r = truth.restitution * v
    after = tr - truth.duration_s
    u = np.select(
        [t < t_launch, t < t_rel, tr < 0.0, tr <= truth.duration_s],
        [
            0.0,
            n.launch_accel_mps2 * (t - t_launch),
            v_release - a_f * (t - t_rel),
            v - impulse / mass_kg,
        ],
        default=-np.maximum(v_r - a_f * after, 0.0),
    )
    accel = -np.gradient(u, t) + n.accel_noise_mps2 * rng.standard_normal(t.size)
    shares = np.array([0.38, 0.33, 0.29]) + rng.uniform(-0.03, 0.03, 3)
    shares /= shares.sum()
    cells = shares[:, None] * s[None, :] + rng.uniform(-1, 1, (3, 1)) * n.force_offset_n
    cells += n.force_noise_n * rng.standard_normal(cells.shape)
    trigger = np.where((t >= 0.0) & (t < 0.01), 5.0, 0.0) + 0.01 * rng.standard_normal(t.size)
    f_clock = 10.0 + float(rng.uniform(0.0, 5.0))
    force_tab = {
        "time_s": t + f_clock,
        **{f"force_{i + 1}_n": cells[i] for i in range(3)},
        "accel_mps2": accel,
        "trigger_v": trigger,
    }

    r_clock = 1000.0 + float(rng.uniform(0.0, 500.0))
    rt = np.arange(-0.04, t[-1] - 0.01, 1.0 / n.range_rate_hz)
    rt = rt + 2e-5 * rng.standard_normal(rt.size)
    d_true = np.interp(rt, t, _distance(t, u, t_c, 0.12))
    d = d_true + n.range_sigma_m * rng.standard_normal(rt.size)
    d = np.round(d / n.range_quantum_m) * n.range_quantum_m
    n_out = round(n.outlier_fraction * rt.size)
    slots = rng.choice(
        np.arange(2, rt.size - 2, 3), size=min(n_out, (rt.size - 4) // 3), replace=False
    )
    jumps = rng.uniform(0.05, 0.5, slots.size) * rng.choice([-1.0, 1.0], slots.size)
    jumped = np.where(d[slots] + jumps > 0.0, d[slots] + jumps, d[slots] - jumps)
    d[slots] = np.where(rng.uniform(size=slots.size) < 0.3, 0.0, jumped)
    range_tab = {"time_s": rt + r_clock, "distance_m": d}
    out = TrialTruth(
        truth.trial_id,
        v,
        truth.restitution,
        truth.f_max_n,
        truth.duration_s,
        truth.impulse_ns,
        t_c,
        sorted(int(i) for i in slots),
    )
    return force_tab, range_tab, r_clock, out


def write_csv(path: Path, table: dict[str, np.ndarray]) -> None:
    cols = np.column_stack(list(table.values()))
    np.savetxt(path, cols, delimiter=",", header=",".join(table), comments="", fmt="%.7f")


def write_campaign(
    outdir: Path | str,
    configs: list[str],
    n_trials: int = 4,
    seed: int = 0,
    noise: SynthNoise | None = None,
    spread: float = 1.0,
) -> Path:
    """Write trials/*.csv, manifest.toml and truth.toml; returns the manifest's path."""
    outdir, noise = Path(outdir), noise or SynthNoise()
    rows = [ROWS[c] for c in configs]
    if len({r.airframe_id for r in rows}) != 1:
        raise ValueError(f"configurations {configs} are of different airframes; one per campaign")
    (outdir / "trials").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    trials, truths = [], {}
    for key, row in zip(configs, rows, strict=True):
        for k in range(n_trials):
            tid = f"{key}-{k + 1:02d}"
            truth = draw_truth(rng, row, tid, spread)
            ftab, rtab, r_trig, truth = synth_trial(rng, truth, row.mass_kg, noise)
            write_csv(outdir / "trials" / f"{tid}_force.csv", ftab)
            write_csv(outdir / "trials" / f"{tid}_range.csv", rtab)
            trials.append(
                {
                    "id": tid,
                    "tilt_deg": row.tilt_deg,
                    "force_csv": f"trials/{tid}_force.csv",
                    "range_csv": f"trials/{tid}_range.csv",
                    "trigger_range_s": r_trig,
                }
            )
            truths[tid] = {
                "speed_mps": truth.speed_mps,
                "restitution": truth.restitution,
                "rebound_speed_mps": truth.rebound_speed_mps,
                "ec_r": truth.ec_r,
                "f_max_n": truth.f_max_n,
                "duration_s": truth.duration_s,
                "impulse_ns": truth.impulse_ns,
                "contact_start_s": truth.contact_start_s,
                "outlier_indices": truth.outlier_indices,
            }
    r0 = rows[0]
    manifest = {
        "format": FORMAT,
        "date": "2026-01-01",
        "airframe": {
            "id": r0.airframe_id,
            "name": r0.name,
            "mass_kg": r0.mass_kg,
            "max_speed_mps": r0.max_speed_mps,
            "max_decel_mps2": r0.max_decel_mps2,
            "notes": f"synthetic campaign ({', '.join(configs)}, seed {seed})",
        },
        "sensors": {
            "force_rate_hz": noise.force_rate_hz,
            "range_rate_hz": noise.range_rate_hz,
            "force_columns": ["force_1_n", "force_2_n", "force_3_n"],
            "accel_column": "accel_mps2",
        },
        "units": {"time": "s", "force": "N", "distance": "m", "acceleration": "m/s^2"},
        "trials": trials,
    }
    path = outdir / "manifest.toml"
    path.write_text(tomli_w.dumps(manifest))
    (outdir / "truth.toml").write_text(tomli_w.dumps({"trials": truths}))
    return path
