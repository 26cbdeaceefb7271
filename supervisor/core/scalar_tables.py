"""The CapModel and the person snapshot as Python lists, for the per-drone fast path.

Built once per model (cached weakly) and once per snapshot, so that `scalar.decide_scalar`
reads floats from lists instead of indexing numpy arrays element by element.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from profiles.models import AltitudeBands
from supervisor.core.capmodel import CapModel
from supervisor.core.state import PersonSnapshot

Edges = tuple[tuple[float, float, float, float], ...]  # (x0, y0, x1, y1) per polygon edge


@dataclass(frozen=True)
class VariantTables:
    zone_index: int
    latency_s: float
    margin_m: float
    human_speed_mps: float
    fixed_region: int | None  # None: altitude bands
    band_margin_m: float
    scale_by_height: bool
    # per airframe, the altitude band bounds (lo, hi) unscaled, as region_mask computes them
    band_bounds: list[tuple[list[float], list[float]]]
    speed_mps: list[list[list[float]]]  # [airframe][model][region]
    extrapolated: list[list[list[bool]]]
    non_monotonic: list[list[list[bool]]]


@dataclass(frozen=True)
class Tables:
    """A CapModel's arrays as Python lists, built once per model."""

    usable: bool  # False when a force table holds NaN (the vectorized core decides then)
    n_regions: int
    max_speed: list[float]
    decel: list[float]
    radius: list[float]
    tilts: list[list[float]]
    valid: list[list[bool]]
    tilt_next: list[list[float]]
    tilt_prev: list[list[float]]
    tilt_lo: list[float]
    tilt_hi: list[float]
    bands: list[tuple[float, float]]
    ref_height_m: float
    walk_speed_mps: float
    # per zone: edges, z range, the polygon's y extent (lowest, highest vertex), speed limit
    zones: tuple[tuple[Edges, float, float, float, float, float], ...]
    variants: tuple[VariantTables, ...]
    variant_zone_index: list[int]
    overrides: tuple[tuple[int, int], ...]  # (variant, its zone) of every zone override
    # scalar_bands.BandCells per (variant, airframe, person height or None), filled as used
    band_cells: dict[tuple[int, int, float | None], Any] = field(
        default_factory=dict, compare=False, repr=False
    )


_CACHE: weakref.WeakKeyDictionary[CapModel, Tables] = weakref.WeakKeyDictionary()


def edges_of(polygon_xy: npt.NDArray[np.float64]) -> Edges:
    """A polygon's edges, vertex k to vertex k+1 (wrapping), as points_in_polygon pairs them."""
    pts = polygon_xy.tolist()
    return tuple((*pts[k], *pts[(k + 1) % len(pts)]) for k in range(len(pts)))


def inside(x: float, y: float, edges: Edges) -> bool:
    """geometry.points_in_polygon for one point: even-odd rule, same arithmetic.

    A point below the polygon's lowest vertex or at or above its highest is outside: no edge
    straddles its y (`(y0 > y) != (y1 > y)` is false for every edge), so callers may test that
    first and skip the edges."""
    crossings = 0
    for x0, y0, x1, y1 in edges:
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            crossings += 1
    return crossings % 2 == 1


def _bounds(model: CapModel, s: float, reach: float) -> tuple[list[float], list[float]]:
    lo = [b0 * s - reach for b0, _ in model.bands_m.tolist()]
    hi = [b1 * s + reach for _, b1 in model.bands_m.tolist()]
    return lo, hi


def tables_of(model: CapModel) -> Tables:
    t = _CACHE.get(model)
    if t is not None:
        return t
    variants = []
    for v in model.variants:
        p = v.policy
        sel = p.region_selection
        bands = sel if isinstance(sel, AltitudeBands) else None
        margin = 0.0 if bands is None else bands.margin_m
        variants.append(
            VariantTables(
                zone_index=v.zone_index,
                latency_s=p.response_latency_s,
                margin_m=p.margin_m,
                human_speed_mps=p.human_speed_mps,
                fixed_region=model.fixed_region(p),
                band_margin_m=0.0 if bands is None else bands.margin_m,
                scale_by_height=bands is not None and bands.scale_by_person_height,
                band_bounds=[_bounds(model, 1.0, r + margin) for r in model.radius_m.tolist()],
                speed_mps=v.speed_mps.tolist(),
                extrapolated=v.extrapolated.tolist(),
                non_monotonic=v.non_monotonic.tolist(),
            )
        )
    t = Tables(
        usable=not any(np.isnan(v.speed_mps).any() for v in model.variants)
        and not np.isnan(model.zone_speed_mps).any(),
        n_regions=model.n_regions,
        max_speed=model.max_speed_mps.tolist(),
        decel=model.max_decel_mps2.tolist(),
        radius=model.radius_m.tolist(),
        tilts=model.tilts_deg.tolist(),
        valid=model.models_valid.tolist(),
        tilt_next=model.tilt_next_deg.tolist(),
        tilt_prev=model.tilt_prev_deg.tolist(),
        tilt_lo=model.tilt_lo_deg.tolist(),
        tilt_hi=model.tilt_hi_deg.tolist(),
        bands=[(float(a), float(b)) for a, b in model.bands_m.tolist()],
        ref_height_m=model.regions.reference_height_m,
        walk_speed_mps=model.policy.human_speed_mps,
        zones=tuple(
            (edges_of(poly), z0, z1, float(poly[:, 1].min()), float(poly[:, 1].max()), speed)
            for poly, (z0, z1), speed in zip(
                model.zone_polygons,
                model.zone_z_m.tolist(),
                model.zone_speed_mps.tolist(),
                strict=True,
            )
        ),
        variants=tuple(variants),
        variant_zone_index=model.variant_zone_index.tolist(),
        overrides=tuple((vi, v.zone_index) for vi, v in enumerate(variants) if vi > 0),
    )
    _CACHE[model] = t
    return t


class Persons(NamedTuple):  # a tuple: built for every decision, cheaper than a dataclass
    """The snapshot as lists, with what proximity precomputes per person."""

    # per person (x, y, h, sigma, walk): h the reference height where unknown; sigma and the
    # walk during the frame's age are subtracted from the distance in that order
    people: list[tuple[float, float, float, float, float]]
    height: list[float]  # as reported (NaN when unknown)
    stale: list[int]  # stale source indices, in order
    coverage: list[Edges | None]
    any_required: bool


@dataclass(frozen=True)
class _PersonLists:
    """What does not depend on `now`: the snapshot's person arrays as lists."""

    ok: bool  # every position finite, every sigma finite and >= 0
    x: list[float]
    y: list[float]
    h: list[float]
    height: list[float]
    sigma: list[float]
    speed: list[float]  # the walk speed bound: reported |v|, else the policy's human speed


# The last snapshot's lists, keyed by its (shared, read-only) person arrays and the tables:
# DetectionState.snapshot reuses its fused arrays until a frame arrives, so consecutive
# decisions convert them once. One entry; replacing it is a single atomic assignment.
_LAST: tuple[tuple[object, ...], Tables, _PersonLists] | None = None


def _lists(t: Tables, persons: PersonSnapshot) -> _PersonLists:
    global _LAST
    arrays = (persons.position_m, persons.sigma_m, persons.height_m, persons.speed_bound_mps)
    last = _LAST
    if (
        last is not None
        and last[1] is t
        and all(a is b for a, b in zip(last[0], arrays, strict=True))
    ):
        return last[2]
    pos = persons.position_m.tolist()
    sigma = persons.sigma_m.tolist()
    ok = all(map(math.isfinite, (c for p in pos for c in p))) and all(
        math.isfinite(s) and s >= 0 for s in sigma
    )
    height = persons.height_m.tolist()
    ref_h, walk = t.ref_height_m, t.walk_speed_mps
    lists = _PersonLists(
        ok=ok,
        x=[p[0] for p in pos],
        y=[p[1] for p in pos],
        h=[h if math.isfinite(h) else ref_h for h in height],
        height=height,
        sigma=sigma,
        speed=[v if math.isfinite(v) else walk for v in persons.speed_bound_mps.tolist()],
    )
    if not any(a.flags.writeable for a in arrays):  # only arrays nobody can change are cached
        _LAST = (arrays, t, lists)
    return lists


def persons_of(t: Tables, persons: PersonSnapshot) -> Persons | None:
    """The snapshot for the fast path; None when a person is non-finite (the vectorized core
    then answers with hovers)."""
    lists = _lists(t, persons)
    if not lists.ok:
        return None
    age = persons.age_ns.tolist()
    people = [
        (x, y, h, s, v * (a * 1e-9))
        for x, y, h, s, v, a in zip(
            lists.x, lists.y, lists.h, lists.sigma, lists.speed, age, strict=True
        )
    ]
    stale = [i for i, x in enumerate(persons.source_stale.tolist()) if x]
    polygons = [persons.source_coverage[i] for i in stale]
    return Persons(
        people=people,
        height=lists.height,
        stale=stale,
        coverage=[None if poly is None else edges_of(poly) for poly in polygons],
        any_required=True in persons.source_required.tolist(),
    )
