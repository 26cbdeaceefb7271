"""The core's per-drone fast path: `engine.decide_vectorized`, one drone at a time, in floats.

A supervisor answers most commands one or a few at a time, and replay re-decides one logged
batch at a time. For a handful of drones the vectorized core spends nearly all of its ~0.2 ms
on numpy's per-call overhead (about a hundred operations on arrays of length one), so this
module does the same arithmetic on Python floats, in the same order, and builds the same
`DecisionBatch`.

Per call, the rows' state is read once (one `tolist` per array, one arccos over every row's
tilt), and what rows share is worked out once: the impact models bracketing a tilt, and the
regions in reach by altitude (scalar_bands.py, kept per model). Then each row is plain float
arithmetic.

It is an optimisation, never a second opinion: every operation mirrors one in the vectorized
core (same operands, same order, so IEEE-754 gives the same bits; the one transcendental,
arccos, goes through numpy's own ufunc), and tests/core/test_scalar_equivalence.py holds the
two equal, field by field and bit for bit, over random fleets, persons, tilts, zones, policies
and stale inputs. Anything unusual — a non-finite or degenerate input, a non-finite person, a
table holding NaN — returns None, and the caller uses the vectorized core, which owns every
conservative answer for bad input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from supervisor.core.capmodel import TILT_TOLERANCE_DEG, CapModel, Timeouts
from supervisor.core.decision import SAFETY_SHRINK, DecisionBatch
from supervisor.core.geometry import MIN_QUAT_NORM2
from supervisor.core.reasons import (
    B_COMMAND_INVALID,
    B_COMMAND_STALE,
    B_FORCE,
    B_PLATFORM,
    B_POSE_INVALID,
    B_POSE_STALE,
    B_SEPARATION,
    B_ZONE,
    F_NO_SOURCES,
    F_NON_MONOTONIC_FIT,
    F_ORIENTATION_EXTRAPOLATED,
    F_PERSON_HEIGHT_SCALED,
    F_REGION_NEAREST_BAND,
    F_SOURCE_STALE,
    F_SPEED_EXTRAPOLATED,
    F_ZONE_OVERRIDE,
)
from supervisor.core.scalar_bands import regions_at
from supervisor.core.scalar_tables import (
    Persons,
    Tables,
    VariantTables,
    inside,
    persons_of,
    tables_of,
)
from supervisor.core.separation import MAX_DISTANCE_M
from supervisor.core.state import FleetState, PersonSnapshot

_INF = math.inf
_NAN = math.nan


def decide_scalar(
    model: CapModel,
    fleet: FleetState,
    persons: PersonSnapshot,
    now_ns: int,
    timeouts: Timeouts,
    rows: Sequence[int],
) -> DecisionBatch | None:
    """The vectorized core's batch for fleet `rows`, or None where it must decide instead
    (always under the closing-speed separation model: only the vectorized core has it)."""
    if model.closing:
        return None
    t = tables_of(model)
    if not t.usable:
        return None
    ps = persons_of(t, persons)
    if ps is None:
        return None
    inputs = _inputs(fleet, rows)
    if inputs is None:
        return None
    models: _Models = {}  # this call's bracketing impact models, per airframe and tilt
    floats: list[float] = []  # every row's columns, one after the other (flat lists convert
    ints: list[int] = []  # to arrays faster than lists of tuples)
    vectors: list[float] = []
    for row in zip(*inputs, strict=True):
        row_floats, row_ints, row_vectors = _row(t, ps, row, now_ns, timeouts, models)
        floats += row_floats
        ints += row_ints
        vectors += row_vectors
    # one array per kind, one contiguous row per column
    n = len(inputs[0])
    f = np.array(floats, dtype=np.float64).reshape(n, 9).T.copy()
    k = np.array(ints, dtype=np.int64).reshape(n, 9).T.copy()
    v = np.array(vectors, dtype=np.float64).reshape(n, 6)
    return DecisionBatch(
        now_ns=int(now_ns),
        drone_ids=tuple(fleet.ids[i] for i in rows),
        cap_mps=f[0],
        binding=k[0],
        flags=k[1],
        platform_cap_mps=f[1],
        zone_cap_mps=f[2],
        force_cap_mps=f[3],
        separation_cap_mps=f[4],
        limited_velocity_mps=v[:, :3].copy(),
        limited_yaw_rate_rps=f[5],
        command_velocity_mps=v[:, 3:].copy(),
        command_stamp_ns=k[2],
        pose_stamp_ns=k[3],
        nearest_person=k[4],
        nearest_distance_m=f[6],
        region_index=k[5],
        model_index=k[6],
        impact_tilt_deg=f[7],
        tilt_deg=f[8],
        zone_index=k[7],
        stale_source=k[8],
        person_ids=persons.person_ids,
        person_sources=persons.person_source_ids,
        source_ids=persons.source_ids,
        region_ids=model.region_ids,
        zone_ids=model.zone_ids,
        invalid_reason=tuple(fleet.invalid_reason[i] for i in rows),
    )


# One drone's inputs, as `_inputs` reads them: position, command, yaw rate, tilt, airframe,
# pose stamp, command stamp, pose invalid, command invalid.
_Row = tuple[
    list[float], list[float], float, float, int, int, int, bool, bool
]  # fmt: skip
_Models = dict[tuple[int, float], tuple[tuple[int, ...], bool]]


def _inputs(fleet: FleetState, rows: Sequence[int]) -> tuple[list[Any], ...] | None:
    """The rows' inputs as Python lists, one `tolist` per array rather than one numpy read per
    element, and every tilt from one arccos over all rows; None if any input is non-finite or
    a quaternion degenerate (the vectorized core answers those)."""
    arrays = [getattr(fleet, name) for name in _READ]
    if isinstance(rows, range) and rows == range(len(fleet)):
        columns = [a.tolist() for a in arrays]
    else:  # a few served rows of a larger fleet: read just those, one take per array
        # (a read per row and array cost 9.0 / 21.6 / 39.9 / 133 µs for 1 / 4 / 8 / 30 rows,
        # one take 8.4 / 9.8 / 12.6 / 25.3: timeit, 100 drones; the same values)
        idx = np.array(rows, dtype=np.intp)
        columns = [a[idx].tolist() for a in arrays]
    pos, quat, vel, cmd, yaw, af, pose_stamp, pose_invalid, cmd_stamp, cmd_invalid = columns
    clipped = []
    for (px, py, pz), (qw, qx, qy, qz), (vx, vy, vz), (cx, cy, cz), y in zip(
        pos, quat, vel, cmd, yaw, strict=True
    ):
        # A NaN or an infinity anywhere makes the sum non-finite (so may finite values whose
        # sum overflows: the vectorized core decides those too, as it does every refusal here)
        if not math.isfinite(px + py + pz + qw + qx + qy + qz + vx + vy + vz + cx + cy + cz + y):
            return None
        n2 = qw * qw + qx * qx + qy * qy + qz * qz
        if not n2 > MIN_QUAT_NORM2:
            return None
        cos = 1.0 - 2.0 * (qx * qx + qy * qy) / n2
        if not math.isfinite(cos):
            return None
        clipped.append(min(max(cos, -1.0), 1.0))
    # numpy's arccos over the same values as the vectorized core's (geometry.tilt_deg)
    tilt = np.degrees(np.arccos(np.array(clipped, dtype=np.float64))).tolist()
    return pos, cmd, yaw, tilt, af, pose_stamp, cmd_stamp, pose_invalid, cmd_invalid


_READ = (
    "position_m",
    "orientation_wxyz",
    "velocity_mps",
    "cmd_velocity_mps",
    "cmd_yaw_rate_rps",
    "airframe_index",
    "pose_stamp_ns",
    "pose_invalid",
    "cmd_stamp_ns",
    "cmd_invalid",
)


def _row(
    t: Tables,
    ps: Persons,
    row: _Row,
    now_ns: int,
    timeouts: Timeouts,
    models: _Models,
) -> tuple[tuple[float, ...], tuple[int, ...], tuple[float, ...]]:
    """One drone's decision columns, in engine.decide_vectorized's order of operations.

    `models` holds, for this call only, the impact models bracketing a tilt (per airframe and
    tilt: most rows share one); the regions in reach come from scalar_bands' cells."""
    (px, py, pz), (cx, cy, cz), cmd_yaw, tilt, af, pose_stamp, cmd_stamp, pose_bad, cmd_bad = row
    platform = t.max_speed[af]
    radius = t.radius[af]
    flags = 0

    # ---- nearest person (proximity.person_distances_m), then stale sources and no sources
    j = -1
    d_near = _INF
    if ps.people:
        best_d = _INF
        floor_z = 0.0 if pz < 0.0 else pz  # max(pz, 0.0), the same for every person
        for k, (x, y, h, sigma, walk) in enumerate(ps.people):
            dx = px - x
            dy = py - y
            dz = pz - (h if h < floor_z else floor_z)  # min(max(pz, 0.0), h)
            d = math.sqrt(dx * dx + dy * dy + dz * dz) - sigma - walk - radius
            if j < 0 or d < best_d:
                best_d, j = d, k
        d_near = max(best_d, 0.0)
    stale_source = -1
    for s, cov in zip(ps.stale, ps.coverage, strict=True):
        if cov is None or inside(px, py, cov):
            if stale_source < 0:
                stale_source = s
            d_near = 0.0
    if stale_source >= 0:
        flags |= F_SOURCE_STALE
    if not ps.any_required:
        d_near = 0.0
        flags |= F_NO_SOURCES
    near_h = ps.height[j] if j >= 0 else _NAN

    # ---- zones (the polygon's y extent first: outside it, no edge is crossed) and the
    # policy variants that apply: the zones' overrides, else the base policy
    in_zones = []
    zone_cap = _INF
    zone_idx = -1
    for zi, (edges, z0, z1, y_lo, y_hi, speed_limit) in enumerate(t.zones):
        if pz >= z0 and pz <= z1 and py >= y_lo and py < y_hi and inside(px, py, edges):
            in_zones.append(zi)
            if speed_limit < zone_cap:
                zone_cap, zone_idx = speed_limit, zi
    applicable = [vi for vi, zi in t.overrides if zi in in_zones] if in_zones else []
    variants = t.variants

    # ---- impact models bracketing the tilt (selection.impact_model_mask)
    key = (af, tilt)
    bracket = models.get(key)
    if bracket is None:
        bracket = models[key] = _bracketing(t, af, tilt)
    kmodels, extrap = bracket

    # ---- force and separation caps per variant; the most restrictive applicable one wins
    n_regions = t.n_regions
    best = force = sep = _INF
    region = kbest = vbest = extra = 0
    for vi in applicable or (0,):
        var = variants[vi]
        least, nearest_band, scaled = regions_at(t, vi, var, af, pz, near_h)
        f_v, idx = _INF, 0  # argmin over (model, region), first minimum, as np.argmin
        for k in kmodels:
            cap_k, r = least[k]
            if cap_k < f_v:
                f_v, idx = cap_k, k * n_regions + r
        k_v, r_v = idx // n_regions, idx % n_regions
        s_v = _separation(d_near, var, t.decel[af])
        fused = max(f_v, s_v)
        if fused < best:
            best, force, sep, region, kbest, vbest = fused, f_v, s_v, r_v, k_v, vi
            extra = (
                (F_SPEED_EXTRAPOLATED if var.extrapolated[af][k_v][r_v] else 0)
                | (F_NON_MONOTONIC_FIT if var.non_monotonic[af][k_v][r_v] else 0)
                | (F_REGION_NEAREST_BAND if nearest_band else 0)
                | (F_PERSON_HEIGHT_SCALED if scaled else 0)
                | (F_ZONE_OVERRIDE if vi > 0 else 0)
            )
    flags |= extra
    if extrap:
        flags |= F_ORIENTATION_EXTRAPOLATED
    if zone_idx < 0:
        zone_idx = t.variant_zone_index[vbest]

    # ---- fuse, bind, and let a stale or invalid input force the conservative answer
    cap = min(min(platform, zone_cap), best)
    if zone_cap <= min(platform, best):
        binding = B_ZONE
    elif best <= platform:
        binding = B_FORCE if force >= sep else B_SEPARATION
    else:
        binding = B_PLATFORM
    hover = -1
    if (now_ns - cmd_stamp) > timeouts.command_ns:
        hover = B_COMMAND_STALE
    if cmd_bad:
        hover = B_COMMAND_INVALID
    if (now_ns - pose_stamp) > timeouts.pose_ns:
        hover = B_POSE_STALE
    if pose_bad:
        hover = B_POSE_INVALID
    stops = hover >= 0
    if stops:
        binding = hover
    if hover in (B_POSE_STALE, B_POSE_INVALID):
        cap = 0.0
    speed = math.sqrt(cx * cx + cy * cy + cz * cz)
    scale = cap / speed * SAFETY_SHRINK if speed > cap else 1.0
    limited = (0.0, 0.0, 0.0) if stops else (cx * scale, cy * scale, cz * scale)
    yaw = 0.0 if stops else cmd_yaw
    return (
        (cap, platform, zone_cap, force, sep, yaw, d_near, t.tilts[af][kbest], tilt),
        (binding, flags, cmd_stamp, pose_stamp, j, region, kbest, zone_idx, stale_source),
        (*limited, cx, cy, cz),
    )


def _bracketing(t: Tables, af: int, tilt: float) -> tuple[tuple[int, ...], bool]:
    """selection.impact_model_mask for one tilt: (the models it selects, in order; beyond the
    measured range)."""
    tm, valid = t.tilts[af], t.valid[af]
    nxt, prv = t.tilt_next[af], t.tilt_prev[af]
    extrap = tilt > t.tilt_hi[af] + TILT_TOLERANCE_DEG or tilt < t.tilt_lo[af] - TILT_TOLERANCE_DEG
    chosen = tuple(
        k
        for k in range(len(tm))
        if valid[k]
        and ((tm[k] <= tilt and nxt[k] > tilt) or (tm[k] >= tilt and prv[k] < tilt) or extrap)
    )
    return chosen, extrap


def _separation(d: float, var: VariantTables, decel: float) -> float:
    """separation.separation_cap_mps for one distance, the same operations in the same order."""
    if d == _INF:
        return _INF
    d = min(d, MAX_DISTANCE_M)
    qa = 1.5 / decel
    qb = var.latency_s + var.human_speed_mps / decel
    qc = var.margin_m + var.human_speed_mps * var.latency_s - d
    if not qc < 0.0:
        return 0.0
    disc = qb * qb - 4.0 * qa * qc
    den = qb + math.sqrt(max(disc, 0.0))
    bound = math.sqrt(-qc / qa)
    # den == 0 (qb = 0 and disc underflowed): numpy's root is inf there, and the bound wins
    root = -2.0 * qc / den if den > 0.0 else _INF
    return max(min(root, bound), 0.0)
