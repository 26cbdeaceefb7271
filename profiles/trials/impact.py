"""Stages 3 and 4: the contact window, the rectified impulse, F_max and contact duration.

Contact window. The first sample of the filtered summed force above `force_onset_n` (6 N)
opens the contact; later samples above the onset continue it while the gap between them is
shorter than `max_stage_gap_s` (the force plate's restitution between the paper's "stages"
drops the force below the onset, even negative, while the drone is still in contact). The
window runs from the last crossing of the contact level before the first onset sample to the
first crossing after the last one, both linearly interpolated: Δt = t_end − t_start, the
force zero-crossing duration the paper compares its high-speed video against. The contact
level is zero lifted just above the noise (`contact_level_sigma` (3) × the filtered force's
standard deviation before launch, at least `min_contact_level_n`): a pulse that returns to
zero tangentially would otherwise end wherever the noise last crosses zero.

Impulse (Stage 4, positive-force rectification): J = ∫ max(F, 0) dt over the window
(trapezoid, F taken as 0 at both interpolated ends; the sliver below the contact level is
< level × Δt). Negative plate excursions are excluded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from profiles.trials.errors import TrialError


@dataclass(frozen=True)
class ContactWindow:
    start_s: float
    end_s: float
    first: int  # index of the first sample inside the window
    stop: int  # index one past the last sample inside the window
    peak_index: int

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def _crossing(t: np.ndarray, f: np.ndarray, k: int) -> float:
    """Zero crossing of f between samples k and k+1 (of opposite sign, or one zero)."""
    f0, f1 = float(f[k]), float(f[k + 1])
    frac = f0 / (f0 - f1) if f0 != f1 else 0.0
    return float(t[k] + frac * (t[k + 1] - t[k]))


def contact_window(
    trial_id: str,
    time_s: np.ndarray,
    force_n: np.ndarray,
    onset_n: float,
    max_gap_s: float,
    level_n: float = 0.0,
) -> ContactWindow:
    above = np.flatnonzero(force_n > onset_n)
    if above.size == 0:
        raise TrialError(
            trial_id,
            f"no impact detected: the filtered force peaks at {force_n.max():.2f} N, "
            f"never above the {onset_n:g} N onset",
        )
    gaps = np.flatnonzero(np.diff(time_s[above]) > max_gap_s)
    first_on = int(above[0])
    last_on = int(above[gaps[0]]) if gaps.size else int(above[-1])
    if not level_n < onset_n:
        raise TrialError(
            trial_id,
            f"the force noise ({level_n:.2f} N contact level) reaches the "
            f"{onset_n:g} N onset: too noisy to find a contact",
        )
    g = force_n - level_n
    before = np.flatnonzero(g[:first_on] <= 0.0)
    if before.size == 0:
        raise TrialError(trial_id, "the force record starts during contact (no zero before it)")
    after = np.flatnonzero(g[last_on + 1 :] <= 0.0)
    if after.size == 0:
        raise TrialError(trial_id, "the force record ends during contact (no zero after it)")
    k_start = int(before[-1])
    k_end = last_on + int(after[0])  # g[k_end] > 0 >= g[k_end + 1]
    peak = k_start + 1 + int(np.argmax(force_n[k_start + 1 : k_end + 1]))
    return ContactWindow(
        start_s=_crossing(time_s, g, k_start),
        end_s=_crossing(time_s, g, k_end),
        first=k_start + 1,
        stop=k_end + 1,
        peak_index=peak,
    )


def rectified_impulse_ns(time_s: np.ndarray, force_n: np.ndarray, w: ContactWindow) -> float:
    t = np.concatenate(([w.start_s], time_s[w.first : w.stop], [w.end_s]))
    f = np.concatenate(([0.0], np.maximum(force_n[w.first : w.stop], 0.0), [0.0]))
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))
