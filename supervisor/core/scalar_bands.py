"""The fast path's body-region choice (selection.region_mask, then the force cap's argmin over
impact models and regions) for one drone, looked up by altitude instead of recomputed.

For one policy variant, airframe and person height, every region's band in reach is a fixed
altitude interval [lo, hi]. Those bounds cut the altitude axis into cells: each bound itself,
and the open gaps between consecutive bounds. No bound lies inside a gap, so within a cell
every region is in reach or not whatever the altitude, and so is the result the core derives
from that set alone: per impact model, the least force cap over the regions in reach and the
first region that has it (np.argmin's choice). A cell's answer is computed the first time a
drone is in it, by the same comparisons as before, and then found by bisection. Below every
band or above every band nothing is in reach and the core takes the nearest band, which
depends on the altitude itself: that is computed each time, as before.

It pays for itself in `fleetsafe bench scenario` (altitude bands scaled by person height: the
band test and the argmin were about a tenth of the run) and in every supervisor deciding for
drones near people under an altitude-band policy. The cells are kept per model (on its
`Tables`), keyed by variant, airframe and person height, all of which they are computed from;
the model's tables never change, so a cell cannot go stale. At most `MAX_KEYS` keys are kept
(person heights vary): past that the cache starts again empty.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

from supervisor.core.scalar_tables import Tables, VariantTables

MAX_KEYS = 1024
# per impact model: (least force cap over the regions in reach, the first region with it)
Least = list[tuple[float, int]]


def _least(table: Sequence[Sequence[float]], hit: list[int]) -> Least:
    out = []
    for row in table:
        r = min(hit, key=row.__getitem__)  # the first of the least
        out.append((row[r], r))
    return out


class BandCells:
    """One variant's regions in reach for one airframe and person height, cell by cell."""

    __slots__ = ("bounds", "cells", "edges", "table")

    def __init__(self, bounds: list[tuple[int, float, float]], table: list[list[float]]) -> None:
        self.bounds = bounds  # (region, lo, hi), in region order
        self.table = table  # [model][region] force caps of the variant for the airframe
        self.edges = sorted({x for _, lo, hi in bounds for x in (lo, hi)})
        self.cells: dict[int, Least] = {}

    def at(self, z: float) -> tuple[Least, bool]:
        """(per model, the least cap over the regions in reach at altitude z and its region;
        whether the nearest band stood in for none in reach)."""
        edges = self.edges
        i = bisect.bisect_left(edges, z)
        cell = 2 * i + 1 if i < len(edges) and edges[i] == z else 2 * i
        least = self.cells.get(cell)
        if least is not None:
            return least, False
        hit = [r for r, a, b in self.bounds if z >= a and z <= b]
        if not hit:
            gaps = [max(a - z, z - b) for _, a, b in self.bounds]  # the nearest band
            return _least(self.table, [gaps.index(min(gaps))]), True
        least = self.cells[cell] = _least(self.table, hit)
        return least, False


def regions_at(
    t: Tables, vi: int, var: VariantTables, af: int, z: float, near_h: float
) -> tuple[Least, bool, bool]:
    """For a drone of airframe `af` at altitude `z`, nearest person `near_h` tall (NaN: not
    known), under variant `vi`: (per model, the least cap and its region; nearest band used;
    bands scaled by the person's height)."""
    table = var.speed_mps[af]
    if var.fixed_region is not None:
        return _least(table, [var.fixed_region]), False, False
    scaled = math.isfinite(near_h) and var.scale_by_height
    key = (vi, af, near_h if scaled else None)
    cells = t.band_cells.get(key)
    if cells is None:
        if scaled:
            s = near_h / t.ref_height_m
            reach = t.radius[af] + var.band_margin_m
            lo = [b0 * s - reach for b0, _ in t.bands]
            hi = [b1 * s + reach for _, b1 in t.bands]
        else:
            lo, hi = var.band_bounds[af]  # the same arithmetic with s = 1.0, done once
        if len(t.band_cells) >= MAX_KEYS:
            t.band_cells.clear()
        cells = BandCells(list(zip(range(t.n_regions), lo, hi, strict=True)), table)
        t.band_cells[key] = cells
    least, nearest = cells.at(z)
    return least, nearest, scaled
