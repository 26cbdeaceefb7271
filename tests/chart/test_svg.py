"""profiles.chart.svg: valid SVG, escaped text, skipped and thinned values, ranges, legend."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from profiles.chart import frame
from profiles.chart.svg import MAX_POINTS, Y_PAD, Chart

NS = "{http://www.w3.org/2000/svg}"


def _parse(chart: Chart) -> ET.Element:
    root = ET.fromstring(chart.svg())  # raises on anything that is not well-formed XML
    assert root.tag == f"{NS}svg"
    return root


def _all(root: ET.Element, tag: str) -> list[ET.Element]:
    return list(root.iter(f"{NS}{tag}"))


def _points(el: ET.Element) -> list[tuple[float, float]]:
    pairs = (p.split(",") for p in el.attrib["points"].split())
    return [(float(a), float(b)) for a, b in pairs]


def _texts(root: ET.Element) -> list[str]:
    return [t.text or "" for t in _all(root, "text")]


def test_text_is_escaped_everywhere() -> None:
    nasty = 'a<b & "c"> </svg>'
    ch = Chart(title=nasty, x_label=nasty, y_label=nasty, note=nasty)
    ch.line([0, 1], [0, 1], "#000", label=nasty)
    ch.points([0.5], [0.5], "#000", label=nasty)
    ch.band([0, 1], [0, 0], [1, 1], "#000", nasty)
    ch.span(0.2, 0.4, "#000", nasty)
    ch.polygon([(0, 0), (1, 0), (1, 1)], "#000", "none", nasty)
    ch.text(0.5, 0.5, nasty)
    ch.colourbar(2.0, nasty)
    root = _parse(ch)
    texts = [t.text or "" for t in _all(root, "text")]
    assert texts.count(nasty) == 10  # 4 captions, 4 legend entries, polygon and free text
    assert any(t.endswith(f" {nasty}") for t in texts)  # the colour bar's unit
    assert [t.text for t in _all(root, "title")] == [nasty] * 3  # line, band and span tooltips


def test_an_empty_chart_and_empty_series_render_axes_only() -> None:
    ch = Chart(x_label="x", y_label="y")
    ch.line([], [], "#000", label="nothing")
    ch.points(np.array([]), np.array([]), [], label="no points")
    ch.band([], [], [], "#000")
    root = _parse(ch)
    assert not _all(root, "polyline") and not _all(root, "polygon")
    assert len(_all(root, "circle")) == 1  # the legend's swatch for the points
    f = ch.layout()
    assert (f.x0, f.x1, f.y0, f.y1) == (0.0, 1.0, 0.0, 1.0)
    assert "nothing" in _texts(root) and "no points" in _texts(root)  # still in the legend


def test_values_that_are_not_finite_are_skipped() -> None:
    ch = Chart()
    ch.line([0, 1, math.nan, 3, 4], [0, math.inf, 2, 3, -math.inf], "#000")
    ch.points([0, 1, 2, 3], [math.nan, 1, 2, 3], ["#a00", "#0a0", "#00a", "#aaa"])
    root = _parse(ch)
    (line,) = _all(root, "polyline")
    assert len(_points(line)) == 2  # (0, 0) and (3, 3)
    # a point keeps its own colour when others before it are skipped
    assert [c.attrib["fill"] for c in _all(root, "circle")] == ["#0a0", "#00a", "#aaa"]
    f = ch.layout()
    assert (f.x0, f.x1) == (0.0, 3.0)


def test_colours_must_match_the_points() -> None:
    with pytest.raises(ValueError, match="2 colours for 3 points"):
        Chart().points([0, 1, 2], [0, 1, 2], ["#000", "#111"])


def test_ranges_from_the_data_are_tight_in_x_and_padded_in_y() -> None:
    ch = Chart()
    ch.line([1.0, 3.0], [10.0, 20.0], "#000")
    ch.band([0.0, 2.0], [5.0, 5.0], [6.0, 6.0], "#000")
    ch.span(-100.0, 100.0, "#000")  # outside the ranges: does not widen them
    ch.text(50.0, 50.0, "far away")
    f = ch.layout()
    assert (f.x0, f.x1) == (0.0, 3.0)
    assert (f.y0, f.y1) == pytest.approx((5.0 - 15 * Y_PAD, 20.0 + 15 * Y_PAD))


def test_a_single_point_gets_a_range_around_it() -> None:
    ch = Chart()
    ch.points([2.0], [7.0], "#000")
    f = ch.layout()
    assert f.x0 < 2.0 < f.x1 and f.y0 < 7.0 < f.y1
    (c,) = _all(_parse(ch), "circle")
    assert frame.LEFT < float(c.attrib["cx"]) < frame.LEFT + f.pw


def test_fixed_ranges_clip_lines_and_points_to_the_plot_area() -> None:
    ch = Chart((0.0, 10.0), (0.0, 1.0))
    ch.line([0, 5, 10], [0.5, 50.0, -50.0], "#000")
    ch.points([5], [99.0], "#000")
    ch.span(-5.0, 100.0, "#0f0")
    root = _parse(ch)
    f = ch.layout()
    ys = [y for _, y in _points(_all(root, "polyline")[0])]
    assert min(ys) == pytest.approx(f.top) and max(ys) == pytest.approx(f.top + f.ph)
    assert float(_all(root, "circle")[0].attrib["cy"]) == pytest.approx(f.top)
    stripe = next(r for r in _all(root, "rect") if r.attrib.get("fill") == "#0f0")
    assert float(stripe.attrib["x"]) == frame.LEFT
    assert float(stripe.attrib["width"]) == pytest.approx(f.pw)


def test_long_series_are_thinned() -> None:
    n = 10 * MAX_POINTS + 7
    ch = Chart()
    ch.line(np.arange(n), np.sin(np.arange(n)), "#000")
    ch.points(np.arange(n), np.cos(np.arange(n)), ["#123"] * n)
    root = _parse(ch)
    assert len(_points(_all(root, "polyline")[0])) <= MAX_POINTS
    assert 0 < len(_all(root, "circle")) <= MAX_POINTS


def test_legend_lists_labelled_elements_in_order_with_their_swatch() -> None:
    ch = Chart(title="t")
    ch.span(0.0, 1.0, "#0f0", "window")
    ch.line([0, 1], [0, 1], "#f00", label="line")
    ch.line([0, 1], [1, 0], "#999")  # unlabelled: not in the legend
    ch.points([0.5], [0.5], "#00f", label="dots")
    root = _parse(ch)
    texts = [t.text for t in _all(root, "text")]
    assert [t for t in texts if t in {"window", "line", "dots"}] == ["window", "line", "dots"]
    # the legend sits above the plot area, below the title
    f = ch.layout()
    legend_y = [float(t.attrib["y"]) for t in _all(root, "text") if t.text == "line"]
    assert 16 < legend_y[0] < f.top


def test_equal_aspect_uses_one_scale_for_both_axes() -> None:
    ch = Chart((0.0, 10.0), (0.0, 1.0), width=900, height=520, equal_aspect=True)
    f = ch.layout()
    assert f.pw / (f.x1 - f.x0) == pytest.approx(f.ph / (f.y1 - f.y0))
    assert f.x0 <= 0.0 and f.x1 >= 10.0 and f.y0 <= 0.0 and f.y1 >= 1.0
    ch.circle(5.0, 0.5, 1.0, "#000")
    (e,) = _all(_parse(ch), "ellipse")
    assert float(e.attrib["rx"]) == pytest.approx(float(e.attrib["ry"]), abs=0.1)


def test_ticks_label_the_axes() -> None:
    root = _parse(Chart((0.0, 0.3), (-17.0, -3.0)))
    texts = [t.text for t in _all(root, "text")]
    assert {"0", "0.1", "0.2", "0.3", "-15", "-10", "-5"} <= set(texts)


def test_colourbar_shows_the_ramp_to_its_top() -> None:
    ch = Chart()
    ch.colourbar(8.0, "m/s")
    root = _parse(ch)
    fills = [r.attrib["fill"] for r in _all(root, "rect")]
    assert fills[1] == "#440154" and fills[-1] == "#fde725" and len(fills) == 1 + 30
    assert "8.0 m/s" in [t.text for t in _all(root, "text")]
