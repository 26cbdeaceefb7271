"""Stage 1, synchronisation: put both acquisition clocks on "seconds since the trigger".

The paper's SCADAS (force, acceleration) and the rangefinder laptop record on separate clocks;
a 5 V TTL pulse sent just before launch marks the same instant in both. A stream's trigger time
is either given in the manifest (``trigger_force_s``/``trigger_range_s``, on that stream's own
clock) or found as the first rising crossing of ``trigger_level_v`` in its trigger column,
linearly interpolated between samples (better than one sample; the paper states ±0.1 ms).
"""

from __future__ import annotations

import numpy as np


def rising_edge_s(time_s: np.ndarray, level_v: np.ndarray, threshold_v: float) -> float | None:
    """Time of the first sample-to-sample crossing of `threshold_v` upwards, or None."""
    above = level_v >= threshold_v
    idx = np.flatnonzero(~above[:-1] & above[1:])
    if idx.size == 0:
        return None
    k = int(idx[0])
    v0, v1 = float(level_v[k]), float(level_v[k + 1])
    frac = (threshold_v - v0) / (v1 - v0) if v1 != v0 else 0.0
    return float(time_s[k] + frac * (time_s[k + 1] - time_s[k]))


def aligned(time_s: np.ndarray, trigger_s: float) -> np.ndarray:
    """The stream's time axis in seconds since the trigger."""
    return time_s - trigger_s
