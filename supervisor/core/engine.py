"""`decide`: the whole fleet's caps and limited commands in one vectorized call.

    cap = min(platform max, zone limit, max(force cap, separation cap))

Far from people the separation cap is large and the drone may fly at its platform max; as a
person comes near, the cap converges to the speed at which contact stays within the body
region's force limit (the paper's governor). The most restrictive applicable rule wins, and a
stale or invalid input always forces the conservative answer: hover, or the force cap when a
detection source is silent ("silence is not absence").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from supervisor.core import closing
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import SAFETY_SHRINK, DecisionBatch
from supervisor.core.geometry import norms, points_in_polygon, tilt_deg
from supervisor.core.groups import Groups
from supervisor.core.proximity import person_distances_m
from supervisor.core.reasons import (
    B_CLOSING,
    B_COMMAND_INVALID,
    B_COMMAND_STALE,
    B_FORCE,
    B_INPUT_NONFINITE,
    B_PLATFORM,
    B_POSE_INVALID,
    B_POSE_STALE,
    B_SEPARATION,
    B_ZONE,
    F_CLOSING_OUTSIDE,
    F_NO_SOURCES,
    F_NON_MONOTONIC_FIT,
    F_ORIENTATION_EXTRAPOLATED,
    F_PERSON_HEIGHT_SCALED,
    F_REGION_NEAREST_BAND,
    F_SOURCE_STALE,
    F_SPEED_EXTRAPOLATED,
    F_ZONE_OVERRIDE,
)
from supervisor.core.scalar import decide_scalar
from supervisor.core.selection import impact_model_mask, region_mask
from supervisor.core.separation import separation_cap_mps
from supervisor.core.state import FleetState, PersonSnapshot

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]
# Which path is cheaper, in microseconds fitted to `fleetsafe bench core` and to replaying
# logs on a 2-core box (shipped policies; 1-100 drones, 1-10 persons, 0-2 zones): the fast
# path costs ~6.5 + 0.15 per person + 0.5 per zone for each drone (refitted 17 Dec, when
# reading each call's rows once and looking the regions in reach up roughly halved it); the
# vectorized core ~200 + 70 per zone (each zone adds a polygon test and usually a policy
# variant) + 1 per drone. Both give the same bits: this only picks the cheaper.
SCALAR_ROW_US = 6.5
SCALAR_PERSON_US = 0.15
SCALAR_ZONE_US = 0.5
VECTOR_CALL_US = 200.0
VECTOR_ZONE_US = 70.0
VECTOR_ROW_US = 1.0


def fast_path_cheaper(n_rows: int, n_persons: int, n_zones: int) -> bool:
    """Whether `decide_scalar` is expected to beat `decide_vectorized` for this call."""
    scalar_us = n_rows * (SCALAR_ROW_US + SCALAR_PERSON_US * n_persons + SCALAR_ZONE_US * n_zones)
    vector_us = VECTOR_CALL_US + VECTOR_ZONE_US * n_zones + VECTOR_ROW_US * n_rows
    return n_rows > 0 and scalar_us <= vector_us


def decide(
    model: CapModel,
    fleet: FleetState,
    persons: PersonSnapshot,
    now_ns: int,
    timeouts: Timeouts,
    rows: npt.ArrayLike | None = None,
) -> DecisionBatch:
    """Decide for every drone of `fleet`, or only for the drone indices in `rows`.

    A few drones near a few persons go through the per-drone fast path (`scalar.py`), which
    returns the same batch bit for bit; everything else, and any unusual input, is decided by
    `decide_vectorized`.
    """
    idx: Sequence[int] = (
        range(len(fleet)) if rows is None else np.asarray(rows, dtype=np.int64).ravel().tolist()
    )
    if fast_path_cheaper(len(idx), len(persons.person_ids), len(model.zone_polygons)):
        batch = decide_scalar(model, fleet, persons, now_ns, timeouts, idx)
        if batch is not None:
            return batch
    return decide_vectorized(model, fleet, persons, now_ns, timeouts, rows)


def decide_vectorized(
    model: CapModel,
    fleet: FleetState,
    persons: PersonSnapshot,
    now_ns: int,
    timeouts: Timeouts,
    rows: npt.ArrayLike | None = None,
    groups: Groups | None = None,
) -> DecisionBatch:
    """The reference core: every drone of `fleet` (or of `rows`) at once, as arrays.

    `groups` (from `instants.decide_stacked`): the rows and persons of several instants
    stacked, each row deciding at its own `now_ns` against its own instant's persons and
    sources only, exactly as one call per instant would."""
    if rows is not None:
        fleet = fleet.take(rows)
    n = len(fleet)
    af = fleet.airframe_index
    rows = np.arange(n)
    flags = np.zeros(n, dtype=np.int64)
    platform = model.max_speed_mps[af]

    # ---- input validity: every input has a timeout; non-finite is never "no limit"
    pose_ok = (
        np.isfinite(fleet.position_m).all(1)
        & np.isfinite(fleet.orientation_wxyz).all(1)
        & np.isfinite(fleet.velocity_mps).all(1)
    )
    tilt = tilt_deg(fleet.orientation_wxyz)
    pose_ok &= np.isfinite(tilt)
    tilt_safe = np.where(pose_ok, tilt, 0.0)
    pos = np.where(pose_ok[:, None], fleet.position_m, 0.0)
    now = now_ns if groups is None else groups.now_ns
    pose_stale = (now - fleet.pose_stamp_ns) > timeouts.pose_ns
    cmd_ok = np.isfinite(fleet.cmd_velocity_mps).all(1) & np.isfinite(fleet.cmd_yaw_rate_rps)
    cmd_stale = (now - fleet.cmd_stamp_ns) > timeouts.command_ns
    if groups is None:
        persons_ok = np.full(n, persons_finite(persons))
        no_sources = np.full(n, not persons.source_required.any())
    else:
        persons_ok, no_sources = groups.persons_ok, groups.no_sources

    # ---- nearest person, and "person anywhere" where a covering source is stale
    if persons_ok.any():
        safe_fleet = fleet
        if not pose_ok.all():
            safe_fleet = _with_positions(fleet, pos)
        d_near, j_near = person_distances_m(model, safe_fleet, persons, groups)
        if not persons_ok.all():  # an instant with a non-finite person: it hovers (below)
            d_near, j_near = np.where(persons_ok, d_near, 0.0), np.where(persons_ok, j_near, -1)
    else:
        d_near, j_near = np.zeros(n), np.full(n, -1, dtype=np.int64)
    stale_source = np.full(n, -1, dtype=np.int64)
    for s in np.flatnonzero(persons.source_stale):
        cov = persons.source_coverage[s]
        covered = np.ones(n, dtype=bool) if cov is None else points_in_polygon(pos[:, :2], cov)
        if groups is not None:
            covered &= groups.row_group == groups.source_group[s]
        hit = covered & (stale_source < 0)
        stale_source[hit] = s
        d_near = np.where(covered, 0.0, d_near)
    flags[stale_source >= 0] |= F_SOURCE_STALE
    if no_sources.any():  # nobody is watching: a person could be anywhere
        d_near = np.where(no_sources, 0.0, d_near)
        flags[no_sources] |= F_NO_SOURCES
    near_h = np.full(n, np.nan)
    has_p = j_near >= 0
    if has_p.any():
        near_h[has_p] = persons.height_m[j_near[has_p]]

    # ---- zones: hard limits, and which policy variants apply
    nz = len(model.zone_polygons)
    inside = np.zeros((n, nz), dtype=bool)
    for zi, poly in enumerate(model.zone_polygons):
        zr = model.zone_z_m[zi]
        inside[:, zi] = (
            points_in_polygon(pos[:, :2], poly) & (pos[:, 2] >= zr[0]) & (pos[:, 2] <= zr[1])
        )
    zone_caps = (
        np.where(inside, model.zone_speed_mps[None, :], np.inf) if nz else np.full((n, 0), np.inf)
    )
    zone_cap = zone_caps.min(axis=1) if nz else np.full(n, np.inf)
    zone_idx = np.where(np.isfinite(zone_cap), np.argmin(zone_caps, axis=1) if nz else -1, -1)

    applicable = np.zeros((n, len(model.variants)), dtype=bool)
    for vi, var in enumerate(model.variants):
        if var.zone_index >= 0:
            applicable[:, vi] = inside[:, var.zone_index]
    applicable[:, 0] = ~applicable[:, 1:].any(axis=1)

    # ---- force and separation caps per variant; the most restrictive applicable one wins
    kmask, orient_extrap = impact_model_mask(model, af, tilt_safe)
    geo = None
    if model.closing:
        geo = closing.ClosingInputs(
            model, fleet, pose_ok, pos, persons, groups, stale_source, no_sources
        )
    best = np.full(n, np.inf)
    force = np.full(n, np.inf)
    sep = np.full(n, np.inf)
    region = np.zeros(n, dtype=np.int64)
    kbest = np.zeros(n, dtype=np.int64)
    vbest = np.zeros(n, dtype=np.int64)
    extra_flags = np.zeros(n, dtype=np.int64)
    for vi, var in enumerate(model.variants):
        if not applicable[:, vi].any():
            continue
        rmask, nearest_band, scaled = region_mask(model, vi, pos[:, 2], af, near_h)
        table = var.speed_mps[af]  # (N, K, R)
        w = np.where(kmask[:, :, None] & rmask[:, None, :], table, np.inf).reshape(n, -1)
        idx = np.argmin(w, axis=1)
        f_v = w[rows, idx]
        k_v, r_v = idx // model.n_regions, idx % model.n_regions
        p = var.policy
        s_v = separation_cap_mps(
            d_near, p.response_latency_s, model.max_decel_mps2[af], p.margin_m, p.human_speed_mps
        )
        if geo is not None and var.policy.separation == "closing":
            s_v = np.where(geo.anywhere, s_v, geo.whole_cap(var.policy, f_v))
        fused_v = np.maximum(f_v, s_v)
        take = applicable[:, vi] & (fused_v < best)
        best = np.where(take, fused_v, best)
        force = np.where(take, f_v, force)
        sep = np.where(take, s_v, sep)
        region = np.where(take, r_v, region)
        kbest = np.where(take, k_v, kbest)
        vbest = np.where(take, vi, vbest)
        fl = np.where(var.extrapolated[af, k_v, r_v], F_SPEED_EXTRAPOLATED, 0)
        fl |= np.where(var.non_monotonic[af, k_v, r_v], F_NON_MONOTONIC_FIT, 0)
        fl |= np.where(nearest_band, F_REGION_NEAREST_BAND, 0)
        fl |= np.where(scaled, F_PERSON_HEIGHT_SCALED, 0)
        fl |= np.where(vi > 0, F_ZONE_OVERRIDE, 0)
        extra_flags = np.where(take, fl, extra_flags)
    flags |= extra_flags
    flags[orient_extrap] |= F_ORIENTATION_EXTRAPOLATED
    override_zone = model.variant_zone_index[vbest]
    zone_idx = np.where(zone_idx >= 0, zone_idx, override_zone)

    # ---- fuse, bind, and let every stale or invalid input force the conservative answer
    cap = np.minimum(np.minimum(platform, zone_cap), best)
    binding = np.where(
        zone_cap <= np.minimum(platform, best),
        B_ZONE,
        np.where(
            best <= platform,
            np.where(force >= sep, B_FORCE, B_SEPARATION),
            B_PLATFORM,
        ),
    ).astype(np.int64)
    hover = np.full(n, -1, dtype=np.int64)
    hover = np.where(~cmd_ok, B_COMMAND_INVALID, hover)
    hover = np.where(cmd_stale, B_COMMAND_STALE, hover)
    hover = np.where(fleet.cmd_invalid, B_COMMAND_INVALID, hover)
    hover = np.where(pose_stale, B_POSE_STALE, hover)
    hover = np.where(fleet.pose_invalid, B_POSE_INVALID, hover)
    hover = np.where(~pose_ok, B_INPUT_NONFINITE, hover)
    hover = np.where(persons_ok, hover, B_INPUT_NONFINITE)
    stops = hover >= 0
    binding = np.where(stops, hover, binding)
    # A stale or invalid pose means we do not know where the drone is: its cap is 0.
    pose_bad = (hover == B_POSE_STALE) | (hover == B_POSE_INVALID) | (hover == B_INPUT_NONFINITE)
    cap = np.where(pose_bad, 0.0, cap)

    cmd = np.where(np.isfinite(fleet.cmd_velocity_mps), fleet.cmd_velocity_mps, 0.0)
    closing_person = closing_cap = None
    if geo is not None:
        cmd, closing_person, closing_cap, outside = geo.limit(cmd, cap, force, vbest, stops)
        flags[outside] |= F_CLOSING_OUTSIDE
    speed = norms(cmd)
    if closing_person is not None:
        # the closing cap bound the output unless the speed cap then cut it further (a no-fly
        # zone is the answer there, not a person; the person is still named)
        binding = np.where((closing_person >= 0) & ~(speed > cap), B_CLOSING, binding)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(speed > cap, cap / speed * SAFETY_SHRINK, 1.0)
    limited = np.where(stops[:, None], 0.0, cmd * scale[:, None])
    yaw = np.where(stops | ~np.isfinite(fleet.cmd_yaw_rate_rps), 0.0, fleet.cmd_yaw_rate_rps)

    impact_tilt = model.tilts_deg[af, kbest]
    return DecisionBatch(
        now_ns=int(now_ns),
        drone_ids=fleet.ids,
        cap_mps=cap,
        binding=binding,
        flags=flags,
        platform_cap_mps=platform,
        zone_cap_mps=zone_cap,
        force_cap_mps=force,
        separation_cap_mps=sep,
        limited_velocity_mps=limited,
        limited_yaw_rate_rps=yaw,
        command_velocity_mps=fleet.cmd_velocity_mps.copy(),
        command_stamp_ns=fleet.cmd_stamp_ns.copy(),
        pose_stamp_ns=fleet.pose_stamp_ns.copy(),
        nearest_person=j_near,
        nearest_distance_m=d_near,
        region_index=region,
        model_index=kbest,
        impact_tilt_deg=impact_tilt,
        tilt_deg=tilt,
        zone_index=zone_idx,
        stale_source=stale_source,
        person_ids=persons.person_ids,
        person_sources=persons.person_source_ids,
        source_ids=persons.source_ids,
        region_ids=model.region_ids,
        zone_ids=model.zone_ids,
        invalid_reason=tuple(fleet.invalid_reason),
        separation_model=model.policy.separation
        if geo is None or model.closing_variants.all()
        else tuple(np.where(model.closing_variants[vbest], "closing", "speed").tolist()),
        closing_person=closing_person,
        closing_cap_mps=closing_cap,
    )


def persons_finite(persons: PersonSnapshot) -> bool:
    """Every person's position and uncertainty finite, and no uncertainty negative."""
    return bool(
        np.isfinite(persons.position_m).all()
        and np.isfinite(persons.sigma_m).all()
        and (persons.sigma_m >= 0).all()
    )


def _with_positions(fleet: FleetState, pos: F64) -> FleetState:
    """A shallow view of `fleet` with non-finite positions replaced (distances stay finite)."""
    view = object.__new__(FleetState)
    view.__dict__.update(fleet.__dict__)
    view.position_m = pos
    return view
