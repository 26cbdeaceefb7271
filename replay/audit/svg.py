"""Inline SVG plots for the HTML report: axes, lines, speed-coloured points and trails.

No plotting library and no network: the report must render anywhere, offline.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

# viridis anchors, low to high
_CMAP = ((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37))


def speed_colour(v: float, v_max: float) -> str:
    if not math.isfinite(v) or v_max <= 0:
        return "#999"
    x = min(max(v / v_max, 0.0), 1.0) * (len(_CMAP) - 1)
    i = min(int(x), len(_CMAP) - 2)
    f = x - i
    a, b = _CMAP[i], _CMAP[i + 1]
    r, g, bl = (round(a[k] + (b[k] - a[k]) * f) for k in range(3))
    return f"#{r:02x}{g:02x}{bl:02x}"


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    span = hi - lo
    if span <= 0:
        return [lo]
    raw = span / n
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step) * step
    return [start + k * step for k in range(int((hi - start) / step) + 1)]


def stride(n: int, max_points: int = 1500) -> int:
    return max(1, math.ceil(n / max_points))


class Plot:
    """A plot area with data ranges; methods add SVG elements; `svg()` renders."""

    def __init__(
        self,
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        width: int = 720,
        height: int = 260,
        x_label: str = "",
        y_label: str = "",
        title: str = "",
        equal_aspect: bool = False,
    ) -> None:
        self.w, self.h = width, height
        self.ml, self.mr, self.mt, self.mb = 56, 16, 26, 40
        x0, x1 = x_range
        y0, y1 = y_range
        if x1 <= x0:
            x1 = x0 + 1.0
        if y1 <= y0:
            y1 = y0 + 1.0
        if equal_aspect:
            pw, ph = self.w - self.ml - self.mr, self.h - self.mt - self.mb
            scale = max((x1 - x0) / pw, (y1 - y0) / ph)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            x0, x1 = cx - scale * pw / 2, cx + scale * pw / 2
            y0, y1 = cy - scale * ph / 2, cy + scale * ph / 2
        self.x0, self.x1, self.y0, self.y1 = x0, x1, y0, y1
        self.x_label, self.y_label, self.title = x_label, y_label, title
        self.parts: list[str] = []

    def px(self, x: float) -> float:
        return self.ml + (x - self.x0) / (self.x1 - self.x0) * (self.w - self.ml - self.mr)

    def py(self, y: float) -> float:
        return self.h - self.mb - (y - self.y0) / (self.y1 - self.y0) * (self.h - self.mt - self.mb)

    def _clip_y(self, y: float) -> float:
        return min(max(y, self.y0), self.y1)

    def line(
        self,
        xs: Sequence[float],
        ys: Sequence[float],
        colour: str,
        width: float = 1.5,
        dash: str = "",
        label: str = "",
    ) -> None:
        pts = " ".join(
            f"{self.px(x):.1f},{self.py(self._clip_y(y)):.1f}"
            for x, y in zip(xs, ys, strict=True)
            if math.isfinite(x) and math.isfinite(y)
        )
        if pts:
            d = f' stroke-dasharray="{dash}"' if dash else ""
            t = f"<title>{escape(label)}</title>" if label else ""
            self.parts.append(
                f'<polyline fill="none" stroke="{colour}" stroke-width="{width}"'
                f'{d} points="{pts}">{t}</polyline>'
            )

    def points(
        self, xs: Sequence[float], ys: Sequence[float], colours: Sequence[str], r: float = 1.8
    ) -> None:
        for x, y, c in zip(xs, ys, colours, strict=True):
            if math.isfinite(x) and math.isfinite(y):
                self.parts.append(
                    f'<circle cx="{self.px(x):.1f}" cy="{self.py(self._clip_y(y)):.1f}"'
                    f' r="{r}" fill="{c}"/>'
                )

    def circle(
        self, x: float, y: float, radius: float, colour: str, fill: str = "none", dash: str = ""
    ) -> None:
        rx = abs(self.px(x + radius) - self.px(x))
        ry = abs(self.py(y + radius) - self.py(y))
        d = f' stroke-dasharray="{dash}"' if dash else ""
        self.parts.append(
            f'<ellipse cx="{self.px(x):.1f}" cy="{self.py(y):.1f}" rx="{rx:.1f}" '
            f'ry="{ry:.1f}" stroke="{colour}" fill="{fill}"{d}/>'
        )

    def polygon(
        self, xy: Sequence[tuple[float, float]], colour: str, fill: str, label: str = ""
    ) -> None:
        pts = " ".join(f"{self.px(x):.1f},{self.py(y):.1f}" for x, y in xy)
        self.parts.append(f'<polygon points="{pts}" stroke="{colour}" fill="{fill}"/>')
        if label and xy:
            x, y = xy[0]
            self.text(x, y, label, colour)

    def text(self, x: float, y: float, s: str, colour: str = "#333") -> None:
        self.parts.append(
            f'<text x="{self.px(x) + 3:.1f}" y="{self.py(y) - 3:.1f}" '
            f'font-size="11" fill="{colour}">{escape(s)}</text>'
        )

    def legend(self, items: Sequence[tuple[str, str]]) -> None:
        x = self.ml + 8
        for label, colour in items:
            self.parts.append(
                f'<rect x="{x}" y="8" width="12" height="4" fill="{colour}"/>'
                f'<text x="{x + 16}" y="14" font-size="11">{escape(label)}</text>'
            )
            x += 24 + 7 * len(label)

    def colourbar(self, v_max: float, label: str) -> None:
        x = self.w - self.mr - 150
        for k in range(30):
            c = speed_colour(v_max * k / 29, v_max)
            self.parts.append(f'<rect x="{x + 4 * k}" y="6" width="4" height="8" fill="{c}"/>')
        self.parts.append(
            f'<text x="{x - 4}" y="14" font-size="10" text-anchor="end">0</text>'
            f'<text x="{x + 124}" y="14" font-size="10">{v_max:.1f} {escape(label)}'
            "</text>"
        )

    def svg(self) -> str:
        axes = [
            f'<rect x="{self.ml}" y="{self.mt}" width="{self.w - self.ml - self.mr}" '
            f'height="{self.h - self.mt - self.mb}" fill="#fcfcfc" stroke="#bbb"/>'
        ]
        for t in _ticks(self.x0, self.x1):
            x = self.px(t)
            axes.append(
                f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{self.mt}" y2="{self.h - self.mb}" '
                f'stroke="#eee"/><text x="{x:.1f}" y="{self.h - self.mb + 14}" '
                f'font-size="10" text-anchor="middle">{t:g}</text>'
            )
        for t in _ticks(self.y0, self.y1):
            y = self.py(t)
            axes.append(
                f'<line x1="{self.ml}" x2="{self.w - self.mr}" y1="{y:.1f}" y2="{y:.1f}" '
                f'stroke="#eee"/><text x="{self.ml - 4}" y="{y + 3:.1f}" font-size="10" '
                f'text-anchor="end">{t:g}</text>'
            )
        axes.append(
            f'<text x="{(self.w + self.ml) / 2}" y="{self.h - 6}" font-size="11" '
            f'text-anchor="middle">{escape(self.x_label)}</text>'
        )
        axes.append(
            f'<text transform="translate(12,{(self.h - self.mb + self.mt) / 2}) '
            f'rotate(-90)" font-size="11" text-anchor="middle">'
            f"{escape(self.y_label)}</text>"
        )
        if self.title:
            axes.append(
                f'<text x="{self.w - self.mr}" y="{self.h - 24}" font-size="11" '
                f'text-anchor="end" fill="#555">{escape(self.title)}</text>'
            )
        return (
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.w}" height="{self.h}" '
            f'viewBox="0 0 {self.w} {self.h}" font-family="sans-serif">'
            + "".join(axes)
            + "".join(self.parts)
            + "</svg>"
        )
