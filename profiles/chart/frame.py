"""A chart's frame: where the plot area sits, how data maps onto it, and what is drawn around it
(grid and ticks, axis labels, title, note, legend, colour bar)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from html import escape
from typing import Literal

import numpy as np

from profiles.chart.scale import ramp_colour, ticks

LEFT, RIGHT, BOTTOM, TOP = 56, 16, 40, 26  # margins; the top one holds the legend and colour bar
TITLE_ROW = 20  # added above the legend row when the chart has a title

Swatch = Literal["line", "point", "area"]


@dataclass(frozen=True)
class Frame:
    """The plot area of a `width` × `height` chart, showing x0..x1 and y0..y1."""

    width: int
    height: int
    row: int  # top of the legend row: below the title if there is one
    x0: float
    x1: float
    y0: float
    y1: float

    @staticmethod
    def fit(
        width: int,
        height: int,
        titled: bool,
        x: tuple[float, float],
        y: tuple[float, float],
        equal_aspect: bool = False,
    ) -> Frame:
        """The frame for ranges x and y (of nonzero width), widened to equal scales if asked."""
        f = Frame(width, height, TITLE_ROW if titled else 0, *x, *y)
        if not equal_aspect:
            return f
        scale = max((f.x1 - f.x0) / f.pw, (f.y1 - f.y0) / f.ph)
        cx, cy = (f.x0 + f.x1) / 2, (f.y0 + f.y1) / 2
        hx, hy = scale * f.pw / 2, scale * f.ph / 2
        return Frame(width, height, f.row, cx - hx, cx + hx, cy - hy, cy + hy)

    @property
    def top(self) -> int:
        return self.row + TOP

    @property
    def pw(self) -> int:
        return self.width - LEFT - RIGHT

    @property
    def ph(self) -> int:
        return self.height - self.top - BOTTOM

    def px(self, x: np.ndarray) -> np.ndarray:
        return LEFT + (x - self.x0) / (self.x1 - self.x0) * self.pw

    def py(self, y: np.ndarray, clip: bool = False) -> np.ndarray:
        """Pixel rows of y; with `clip`, values beyond the y range land on its edge."""
        if clip:
            y = np.clip(y, self.y0, self.y1)
        return self.top + (1.0 - (y - self.y0) / (self.y1 - self.y0)) * self.ph

    def fx(self, x: float) -> float:
        return float(self.px(np.asarray(x, dtype=float)))

    def fy(self, y: float) -> float:
        return float(self.py(np.asarray(y, dtype=float)))


def axes(f: Frame, x_label: str, y_label: str) -> list[str]:
    """The plot area's box, grid lines with tick values, and the axis labels."""
    out = [
        f'<rect x="{LEFT}" y="{f.top}" width="{f.pw}" height="{f.ph}" '
        'fill="#fcfcfc" stroke="#bbb"/>'
    ]
    for t in ticks(f.x0, f.x1):
        x = f.fx(t)
        out.append(
            f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{f.top}" y2="{f.top + f.ph}" stroke="#eee"/>'
            f'<text x="{x:.1f}" y="{f.top + f.ph + 14}" font-size="10" '
            f'text-anchor="middle">{t:g}</text>'
        )
    for t in ticks(f.y0, f.y1):
        y = f.fy(t)
        out.append(
            f'<line x1="{LEFT}" x2="{LEFT + f.pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>'
            f'<text x="{LEFT - 4}" y="{y + 3:.1f}" font-size="10" text-anchor="end">{t:g}</text>'
        )
    out.append(
        f'<text x="{LEFT + f.pw / 2}" y="{f.height - 6}" font-size="11" '
        f'text-anchor="middle">{escape(x_label)}</text>'
        f'<text transform="translate(12,{f.top + f.ph / 2}) rotate(-90)" font-size="11" '
        f'text-anchor="middle">{escape(y_label)}</text>'
    )
    return out


def captions(f: Frame, title: str, note: str) -> list[str]:
    """The title, bold at the top left, and a note in grey at the bottom right."""
    out = []
    if title:
        out.append(
            f'<text x="{LEFT}" y="16" font-size="13" font-weight="bold">{escape(title)}</text>'
        )
    if note:
        out.append(
            f'<text x="{f.width - RIGHT}" y="{f.height - 24}" font-size="11" text-anchor="end" '
            f'fill="#555">{escape(note)}</text>'
        )
    return out


def legend(f: Frame, items: Sequence[tuple[Swatch, str, str]]) -> list[str]:
    """(swatch, label, colour) items in a row above the plot area, left to right."""
    out, x, row = [], float(LEFT + 8), f.row
    for kind, label, colour in items:
        c = escape(colour)
        if kind == "line":
            mark = f'<rect x="{x}" y="{row + 8}" width="12" height="4" fill="{c}"/>'
        elif kind == "point":
            mark = f'<circle cx="{x + 6}" cy="{row + 10}" r="3" fill="{c}"/>'
        else:
            mark = f'<rect x="{x}" y="{row + 5}" width="12" height="10" fill="{c}" opacity="0.4"/>'
        out.append(f'{mark}<text x="{x + 16}" y="{row + 14}" font-size="11">{escape(label)}</text>')
        x += 24 + 7 * len(label)
    return out


def colourbar(f: Frame, top: float, unit: str) -> list[str]:
    """The ramp_colour scale from 0 to `top`, above the plot area at the right."""
    x, row = f.width - RIGHT - 150, f.row
    out = [
        f'<rect x="{x + 4 * k}" y="{row + 6}" width="4" height="8" '
        f'fill="{ramp_colour(top * k / 29, top)}"/>'
        for k in range(30)
    ]
    out.append(
        f'<text x="{x - 4}" y="{row + 14}" font-size="10" text-anchor="end">0</text>'
        f'<text x="{x + 124}" y="{row + 14}" font-size="10">{top:.1f} {escape(unit)}</text>'
    )
    return out
