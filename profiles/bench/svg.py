"""Minimal self-contained SVG line/scatter charts for the bench report (no plotting library)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from html import escape

import numpy as np

MAX_POINTS = 3000


@dataclass(frozen=True)
class Series:
    x: np.ndarray
    y: np.ndarray
    color: str
    label: str
    width: float = 1.3
    dash: str | None = None
    points: bool = False  # circles instead of a line


@dataclass(frozen=True)
class Band:
    x: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    color: str
    label: str


@dataclass(frozen=True)
class Span:
    x0: float
    x1: float
    color: str
    label: str


def nice_ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    if not hi > lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(n - 1, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    first = math.ceil(lo / step) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _fmt(v: float) -> str:
    return f"{v:.6g}" if abs(v) >= 1e-9 else "0"


def chart(
    title: str,
    xlabel: str,
    ylabel: str,
    series: list[Series],
    bands: tuple[Band, ...] = (),
    spans: tuple[Span, ...] = (),
    width: int = 760,
    height: int = 280,
) -> str:
    left, right, top, bottom = 64, 16, 28, 44
    pw, ph = width - left - right, height - top - bottom
    xs = [s.x for s in series] + [b.x for b in bands]
    ys = [s.y for s in series] + [b.lo for b in bands] + [b.hi for b in bands]
    allx = np.concatenate([np.asarray(a, dtype=float).ravel() for a in xs])
    ally = np.concatenate([np.asarray(a, dtype=float).ravel() for a in ys])
    allx, ally = allx[np.isfinite(allx)], ally[np.isfinite(ally)]
    x0, x1 = float(allx.min()), float(allx.max())
    y0, y1 = float(ally.min()), float(ally.max())
    pad = 0.05 * (y1 - y0 if y1 > y0 else max(abs(y0), 1.0))
    y0, y1 = y0 - pad, y1 + pad
    if not x1 > x0:
        x0, x1 = x0 - 0.5, x1 + 0.5

    def px(x: np.ndarray | float) -> np.ndarray:
        return left + (np.asarray(x, dtype=float) - x0) / (x1 - x0) * pw

    def py(y: np.ndarray | float) -> np.ndarray:
        return top + (1.0 - (np.asarray(y, dtype=float) - y0) / (y1 - y0)) * ph

    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">',
        f'<text x="{left}" y="16" font-size="13" font-weight="bold">{escape(title)}</text>',
        f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>',
    ]
    for sp in spans:
        xa, xb = float(px(sp.x0)), float(px(sp.x1))
        out.append(
            f'<rect x="{xa:.1f}" y="{top}" width="{max(xb - xa, 0.5):.1f}" height="{ph}" '
            f'fill="{sp.color}" opacity="0.18"><title>{escape(sp.label)}</title></rect>'
        )
    for t in nice_ticks(x0, x1):
        p = float(px(t))
        out.append(
            f'<line x1="{p:.1f}" y1="{top + ph}" x2="{p:.1f}" y2="{top + ph + 4}" '
            f'stroke="#666"/><text x="{p:.1f}" y="{top + ph + 16}" '
            f'text-anchor="middle">{_fmt(t)}</text>'
        )
    for t in nice_ticks(y0, y1):
        p = float(py(t))
        out.append(
            f'<line x1="{left}" y1="{p:.1f}" x2="{left + pw}" y2="{p:.1f}" '
            f'stroke="#eee"/><text x="{left - 6}" y="{p + 4:.1f}" '
            f'text-anchor="end">{_fmt(t)}</text>'
        )
    out.append(
        f'<text x="{left + pw / 2}" y="{height - 8}" text-anchor="middle">{escape(xlabel)}</text>'
    )
    out.append(
        f'<text x="14" y="{top + ph / 2}" text-anchor="middle" '
        f'transform="rotate(-90 14 {top + ph / 2})">{escape(ylabel)}</text>'
    )
    for b in bands:
        pts = np.concatenate(
            [np.column_stack([px(b.x), py(b.hi)]), np.column_stack([px(b.x), py(b.lo)])[::-1]]
        )
        path = " ".join(f"{a:.1f},{c:.1f}" for a, c in pts)
        out.append(
            f'<polygon points="{path}" fill="{b.color}" opacity="0.2" stroke="none">'
            f"<title>{escape(b.label)}</title></polygon>"
        )
    for s in series:
        x, y = np.asarray(s.x, dtype=float), np.asarray(s.y, dtype=float)
        keep = np.isfinite(x) & np.isfinite(y)
        x, y = x[keep], y[keep]
        if x.size > MAX_POINTS:
            step = math.ceil(x.size / MAX_POINTS)
            x, y = x[::step], y[::step]
        if s.points:
            for a, c in zip(px(x), py(y), strict=True):
                out.append(f'<circle cx="{a:.1f}" cy="{c:.1f}" r="3" fill="{s.color}"/>')
        else:
            path = " ".join(f"{a:.1f},{c:.1f}" for a, c in zip(px(x), py(y), strict=True))
            dash = f' stroke-dasharray="{s.dash}"' if s.dash else ""
            out.append(
                f'<polyline points="{path}" fill="none" stroke="{s.color}" '
                f'stroke-width="{s.width}"{dash}/>'
            )
    legend = [(s.label, s.color) for s in series if s.label] + [(b.label, b.color) for b in bands]
    legend += [(sp.label, sp.color) for sp in spans if sp.label]
    lx = left + 8.0
    for label, color in legend:
        out.append(
            f'<rect x="{lx}" y="{top + 6}" width="10" height="10" fill="{color}"/>'
            f'<text x="{lx + 14}" y="{top + 15}">{escape(label)}</text>'
        )
        lx += 24 + 6.5 * len(label)
    out.append("</svg>")
    return "\n".join(out)
