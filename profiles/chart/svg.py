"""One inline SVG chart: lines, points, bands, spans and annotations in data coordinates.

Elements are drawn when `svg()` renders, so an axis range the caller leaves open comes from the
lines, points and bands (x tight, y padded by Y_PAD). Values that are not finite are skipped,
long series thinned to MAX_POINTS, and all text is escaped. No plotting library and no network:
the reports must render anywhere, offline.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from html import escape

import numpy as np
from numpy.typing import ArrayLike

from profiles.chart import frame
from profiles.chart.frame import Frame, Swatch
from profiles.chart.scale import UNDEFINED_COLOUR, extent, widen

MAX_POINTS = 2000  # per line, point set or band
Y_PAD = 0.05
Range = tuple[float, float]
Element = Callable[[Frame], str]


def _coords(x: np.ndarray, y: np.ndarray) -> str:
    return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x.tolist(), y.tolist(), strict=True))


def _dash(dash: str) -> str:
    return f' stroke-dasharray="{escape(dash)}"' if dash else ""


def _tooltip(label: str) -> str:
    return f"<title>{escape(label)}</title>" if label else ""


def _floats(values: ArrayLike) -> np.ndarray:
    return np.asarray(values, dtype=float).ravel()


def _kept(*arrays: np.ndarray) -> np.ndarray:
    """Indices where every array is finite, thinned to at most MAX_POINTS."""
    idx = np.flatnonzero(np.logical_and.reduce([np.isfinite(a) for a in arrays]))
    return idx[:: math.ceil(idx.size / MAX_POINTS)] if idx.size > MAX_POINTS else idx


class Chart:
    """A plot with x and y ranges, fixed or from the data; methods add what it shows."""

    def __init__(
        self,
        x_range: Range | None = None,
        y_range: Range | None = None,
        *,
        width: int = 720,
        height: int = 260,
        title: str = "",
        x_label: str = "",
        y_label: str = "",
        note: str = "",
        equal_aspect: bool = False,
    ) -> None:
        self.width, self.height, self.equal_aspect = width, height, equal_aspect
        self.x_range, self.y_range = x_range, y_range
        self.title, self.x_label, self.y_label, self.note = title, x_label, y_label, note
        self._elements: list[Element] = []
        self._legend: list[tuple[Swatch, str, str]] = []
        self._data_x: list[np.ndarray] = []
        self._data_y: list[np.ndarray] = []
        self._colourbar: tuple[float, str] | None = None

    # data: in the ranges the chart takes from its data, and in the legend when labelled

    def line(
        self,
        xs: ArrayLike,
        ys: ArrayLike,
        colour: str,
        *,
        width: float = 1.5,
        dash: str = "",
        label: str = "",
    ) -> None:
        x, y = _floats(xs), _floats(ys)
        k = _kept(x, y)
        x, y = x[k], y[k]
        self._add_data(x, y, "line", label, colour)

        def draw(f: Frame) -> str:
            return (
                f'<polyline fill="none" stroke="{escape(colour)}" stroke-width="{width}"'
                f'{_dash(dash)} points="{_coords(f.px(x), f.py(y, clip=True))}">'
                f"{_tooltip(label)}</polyline>"
            )

        if x.size:
            self._elements.append(draw)

    def points(
        self,
        xs: ArrayLike,
        ys: ArrayLike,
        colour: str | Sequence[str],
        *,
        r: float = 1.8,
        label: str = "",
    ) -> None:
        """Circles, all of `colour` or each of its own (as many colours as points)."""
        x, y = _floats(xs), _floats(ys)
        colours = [colour] * x.size if isinstance(colour, str) else list(colour)
        if len(colours) != x.size:
            raise ValueError(f"{len(colours)} colours for {x.size} points")
        k = _kept(x, y)
        x, y, cs = x[k], y[k], [escape(colours[i]) for i in k.tolist()]
        self._add_data(x, y, "point", label, colours[0] if colours else UNDEFINED_COLOUR)

        def draw(f: Frame) -> str:
            return "".join(
                f'<circle cx="{a:.1f}" cy="{b:.1f}" r="{r}" fill="{c}"/>'
                for a, b, c in zip(f.px(x).tolist(), f.py(y, clip=True).tolist(), cs, strict=True)
            )

        if x.size:
            self._elements.append(draw)

    def band(
        self, xs: ArrayLike, lo: ArrayLike, hi: ArrayLike, colour: str, label: str = ""
    ) -> None:
        """The area between `lo` and `hi` along `xs`, translucent."""
        x, a, b = _floats(xs), _floats(lo), _floats(hi)
        k = _kept(x, a, b)
        x, a, b = x[k], a[k], b[k]
        self._add_data(np.concatenate([x, x]), np.concatenate([a, b]), "area", label, colour)

        def draw(f: Frame) -> str:
            edge = _coords(f.px(x), f.py(b, clip=True))
            back = _coords(f.px(x[::-1]), f.py(a[::-1], clip=True))
            return (
                f'<polygon points="{edge} {back}" fill="{escape(colour)}" opacity="0.2" '
                f'stroke="none">{_tooltip(label)}</polygon>'
            )

        if x.size:
            self._elements.append(draw)

    def _add_data(self, x: np.ndarray, y: np.ndarray, kind: Swatch, label: str, c: str) -> None:
        self._data_x.append(x)
        self._data_y.append(y)
        if label:
            self._legend.append((kind, label, c))

    # annotations: drawn as given, outside the data ranges

    def span(self, x0: float, x1: float, colour: str, label: str = "") -> None:
        """A translucent stripe across the plot's height from x0 to x1."""
        if label:
            self._legend.append(("area", label, colour))

        def draw(f: Frame) -> str:
            a = max(f.fx(min(x0, x1)), frame.LEFT)
            b = min(f.fx(max(x0, x1)), frame.LEFT + f.pw)
            return (
                f'<rect x="{a:.1f}" y="{f.top}" width="{max(b - a, 0.5):.1f}" height="{f.ph}" '
                f'fill="{escape(colour)}" opacity="0.18">{_tooltip(label)}</rect>'
            )

        if math.isfinite(x0) and math.isfinite(x1):
            self._elements.append(draw)

    def polygon(
        self, xy: Sequence[tuple[float, float]], stroke: str, fill: str, label: str = ""
    ) -> None:
        """A closed outline, with `label` written at its first vertex."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)

        def draw(f: Frame) -> str:
            return (
                f'<polygon points="{_coords(f.px(pts[:, 0]), f.py(pts[:, 1]))}" '
                f'stroke="{escape(stroke)}" fill="{escape(fill)}"/>'
            )

        self._elements.append(draw)
        if label and len(pts):
            self.text(float(pts[0, 0]), float(pts[0, 1]), label, stroke)

    def circle(
        self, x: float, y: float, radius: float, stroke: str, fill: str = "none", dash: str = ""
    ) -> None:
        """A circle of `radius` in data units (an ellipse unless the aspect is equal)."""

        def draw(f: Frame) -> str:
            rx, ry = abs(f.fx(x + radius) - f.fx(x)), abs(f.fy(y + radius) - f.fy(y))
            return (
                f'<ellipse cx="{f.fx(x):.1f}" cy="{f.fy(y):.1f}" rx="{rx:.1f}" ry="{ry:.1f}" '
                f'stroke="{escape(stroke)}" fill="{escape(fill)}"{_dash(dash)}/>'
            )

        self._elements.append(draw)

    def text(self, x: float, y: float, s: str, colour: str = "#333") -> None:
        """`s` just above and to the right of the point (x, y)."""

        def draw(f: Frame) -> str:
            return (
                f'<text x="{f.fx(x) + 3:.1f}" y="{f.fy(y) - 3:.1f}" font-size="11" '
                f'fill="{escape(colour)}">{escape(s)}</text>'
            )

        self._elements.append(draw)

    def colourbar(self, top: float, unit: str) -> None:
        """Show the ramp_colour scale from 0 to `top` (what coloured points mean)."""
        self._colourbar = (top, unit)

    # rendering

    def layout(self) -> Frame:
        """The plot area and the ranges it shows, as the chart stands."""
        x = self.x_range if self.x_range is not None else extent(*self._data_x)
        y = self.y_range if self.y_range is not None else extent(*self._data_y, pad=Y_PAD)
        return Frame.fit(
            self.width, self.height, bool(self.title), widen(*x), widen(*y), self.equal_aspect
        )

    def svg(self) -> str:
        f = self.layout()
        out = [
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{f.width}" height="{f.height}" '
            f'viewBox="0 0 {f.width} {f.height}" font-family="sans-serif">',
            *frame.axes(f, self.x_label, self.y_label),
            *(draw(f) for draw in self._elements),
            *frame.captions(f, self.title, self.note),
            *frame.legend(f, self._legend),
            *(frame.colourbar(f, *self._colourbar) if self._colourbar else ()),
            "</svg>",
        ]
        return "\n".join(out)
