"""Scales for the charts: data extents, round axis ticks, and the viridis colour ramp."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

UNDEFINED_COLOUR = "#999"
# viridis anchors, low to high
_RAMP = ((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37))
_STEPS = (1.0, 2.0, 5.0, 10.0)  # tick spacings, times a power of ten
_EPS = 1e-9


def extent(*values: ArrayLike, pad: float = 0.0) -> tuple[float, float]:
    """(min, max) of the finite values, widened on each side by `pad` times the span.

    A single value is widened by `pad` times its magnitude (at least 1); no finite value at all
    gives (0, 1).
    """
    flat = [np.asarray(v, dtype=float).ravel() for v in values]
    finite = np.concatenate([a[np.isfinite(a)] for a in flat]) if flat else np.empty(0)
    if finite.size == 0:
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo if hi > lo else max(abs(lo), 1.0)
    return lo - pad * span, hi + pad * span


def widen(lo: float, hi: float) -> tuple[float, float]:
    """A usable axis range: finite, ordered, and of nonzero width (a point gets ±0.5)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return 0.0, 1.0
    lo, hi = min(lo, hi), max(lo, hi)
    if not hi - lo > _EPS * max(abs(lo), abs(hi), 1.0):
        return lo - 0.5, hi + 0.5
    return lo, hi


def ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Round values 1, 2 or 5 × 10^k apart within [lo, hi], about `target` intervals of them."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    lo, hi = min(lo, hi), max(lo, hi)
    span = hi - lo
    if span <= 0:
        return [lo]
    if not math.isfinite(span):
        return [lo, hi]
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in _STEPS if m * mag >= raw * (1 - _EPS))
    first, last = math.ceil(lo / step - _EPS), math.floor(hi / step + _EPS)
    # k * step, not a running sum, and rounded to 12 digits: 3 × 0.1 is 0.3, and 0 is 0
    return [float(f"{k * step:.12g}") for k in range(first, last + 1)]


def ramp_colour(value: float, top: float) -> str:
    """The viridis colour of `value` on 0..`top` (clamped to it); grey if either is undefined."""
    if not (math.isfinite(value) and math.isfinite(top)) or top <= 0:
        return UNDEFINED_COLOUR
    x = min(max(value / top, 0.0), 1.0) * (len(_RAMP) - 1)
    i = min(int(x), len(_RAMP) - 2)
    f = x - i
    a, b = _RAMP[i], _RAMP[i + 1]
    r, g, bl = (round(a[k] + (b[k] - a[k]) * f) for k in range(3))
    return f"#{r:02x}{g:02x}{bl:02x}"
