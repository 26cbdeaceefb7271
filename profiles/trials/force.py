"""Stage 2, force: sum the load cells, remove the zero offset, low-pass without phase shift.

The paper filters with a 4th-order Butterworth at 1000 Hz. Here it is applied forwards and
backwards (`scipy.signal.sosfiltfilt`) so the contact window and peak are not delayed; the
effective magnitude response is the filter's squared (8th order, −6 dB at the cutoff).
The zero offset is the mean of the summed force over the record's first `baseline_window_s`
(before launch, when the wall is unloaded).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from profiles.trials.errors import TrialError


def summed_force_n(
    channels_n: np.ndarray, time_s: np.ndarray, baseline_window_s: float
) -> np.ndarray:
    total = channels_n.sum(axis=0)
    quiet = time_s < time_s[0] + baseline_window_s
    return total - float(total[quiet].mean())


def lowpass(
    trial_id: str, force_n: np.ndarray, rate_hz: float, cutoff_hz: float, order: int
) -> np.ndarray:
    if not cutoff_hz < 0.5 * rate_hz:
        raise TrialError(
            trial_id,
            f"force cutoff {cutoff_hz:g} Hz is not below the Nyquist frequency "
            f"{0.5 * rate_hz:g} Hz of the force record",
        )
    sos = butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(force_n.size - 1, 3 * (2 * len(sos) + 1))
    return np.asarray(sosfiltfilt(sos, force_n, padlen=padlen))
