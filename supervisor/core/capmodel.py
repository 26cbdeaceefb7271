"""Everything the core precomputes when profiles and policy load, so no message root-solves.

A *variant* is the base policy (variant 0) or the base with one zone's overrides applied
(variants 1..). Force caps are tabulated for every variant × airframe × impact model × region.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from profiles.models import AirframeProfile, AltitudeBands, BodyRegionTable, Policy
from profiles.physics import ForceCapTable, force_cap_table

F64 = npt.NDArray[np.float64]

# Tilt within this many degrees of a measured model counts as measured (not extrapolated).
TILT_TOLERANCE_DEG = 5.0


@dataclass(frozen=True)
class Timeouts:
    """Every input has a timeout (ns). A detection source may override `detection_ns`."""

    pose_ns: int = 200_000_000
    command_ns: int = 200_000_000
    detection_ns: int = 500_000_000


@dataclass(frozen=True)
class Variant:
    policy: Policy
    zone_index: int  # -1 for the base policy
    tables: tuple[ForceCapTable, ...]  # one per airframe
    speed_mps: F64  # (A, Kmax, R): force caps, +inf where an airframe has fewer models
    extrapolated: npt.NDArray[np.bool_]  # (A, Kmax, R)
    non_monotonic: npt.NDArray[np.bool_]  # (A, Kmax, R)


class CapModel:
    """Airframes, body regions and policy, precomputed into arrays for `engine.decide`."""

    def __init__(
        self,
        airframes: Sequence[AirframeProfile],
        regions: BodyRegionTable,
        policy: Policy,
    ) -> None:
        if not airframes:
            raise ValueError("CapModel needs at least one airframe profile")
        self.airframes = tuple(airframes)
        self.airframe_ids = tuple(a.id for a in self.airframes)
        self.regions = regions
        self.policy = policy
        self.n_regions = len(regions.regions)
        self.k_max = max(len(a.impact_models) for a in self.airframes)
        self.tilts_deg = np.full((len(self.airframes), self.k_max), np.nan)
        for i, a in enumerate(self.airframes):
            self.tilts_deg[i, : len(a.impact_models)] = [m.tilt_deg for m in a.impact_models]
        self.n_models = np.array([len(a.impact_models) for a in self.airframes])
        # For bracketing a tilt between measured models without sorting per call: each model's
        # neighbours (±inf past the ends) and each airframe's measured range.
        self.models_valid = ~np.isnan(self.tilts_deg)
        padded = np.where(self.models_valid, self.tilts_deg, np.inf)
        self.tilt_next_deg = np.concatenate(
            [padded[:, 1:], np.full((len(self.airframes), 1), np.inf)], axis=1
        )
        low_padded = np.where(self.models_valid, self.tilts_deg, -np.inf)
        self.tilt_prev_deg = np.concatenate(
            [np.full((len(self.airframes), 1), -np.inf), low_padded[:, :-1]], axis=1
        )
        self.tilt_lo_deg = np.nanmin(self.tilts_deg, axis=1)
        self.tilt_hi_deg = np.nanmax(self.tilts_deg, axis=1)
        self.mass_kg = np.array([a.mass_kg for a in self.airframes])
        self.max_speed_mps = np.array([a.max_speed_mps for a in self.airframes])
        self.max_decel_mps2 = np.array([a.max_decel_mps2 for a in self.airframes])
        self.max_accel_mps2 = np.array(
            [np.nan if a.max_accel_mps2 is None else a.max_accel_mps2 for a in self.airframes]
        )
        self.radius_m = np.array([a.radius_m for a in self.airframes])
        self.region_ids = tuple(r.id for r in regions.regions)
        self.zone_ids = tuple(z.id for z in policy.zones)
        self.bands_m = np.array([r.height_band_m for r in regions.regions], dtype=np.float64)
        self.zone_speed_mps = np.array(
            [np.inf if z.speed_limit_mps is None else z.speed_limit_mps for z in policy.zones]
        )
        self.zone_polygons = tuple(np.array(z.polygon_xy_m, dtype=np.float64) for z in policy.zones)
        self.zone_z_m = np.array([z.z_range_m for z in policy.zones]).reshape(-1, 2)
        variants = [self._variant(policy, -1)]
        for zi, z in enumerate(policy.zones):
            if z.overrides is not None:
                variants.append(self._variant(policy.with_overrides(z.overrides), zi))
        self.variants = tuple(variants)
        # the closing-speed separation model, in the base policy or in a zone's overrides
        self.closing_variants = np.array([v.policy.separation == "closing" for v in variants])
        self.closing = bool(self.closing_variants.any())
        if self.closing:
            missing = [a.id for a in self.airframes if a.max_accel_mps2 is None]
            if missing:
                raise ValueError(
                    f'policy {policy.id!r}: separation = "closing" needs max_accel_mps2 in '
                    f"every airframe profile; missing in {missing} (docs/closing.md)"
                )
        self.variant_zone_index = np.array([v.zone_index for v in variants], dtype=np.int64)
        # zone index -> variant index (or -1 when the zone only limits speed)
        self.zone_variant = np.full(len(policy.zones), -1, dtype=np.int64)
        for vi, v in enumerate(self.variants):
            if v.zone_index >= 0:
                self.zone_variant[v.zone_index] = vi

    def _variant(self, policy: Policy, zone_index: int) -> Variant:
        tables = tuple(force_cap_table(a, self.regions, policy) for a in self.airframes)
        shape = (len(self.airframes), self.k_max, self.n_regions)
        speed = np.full(shape, np.inf)
        extrap = np.zeros(shape, dtype=bool)
        nonmono = np.zeros(shape, dtype=bool)
        for i, t in enumerate(tables):
            k = t.speed_mps.shape[0]
            speed[i, :k] = t.speed_mps
            for kk in range(k):
                for r in range(self.n_regions):
                    extrap[i, kk, r] = t.caps[kk][r].extrapolated
                    nonmono[i, kk, r] = t.caps[kk][r].non_monotonic
        return Variant(policy, zone_index, tables, speed, extrap, nonmono)

    def airframe_index(self, airframe_id: str) -> int:
        try:
            return self.airframe_ids.index(airframe_id)
        except ValueError:
            raise KeyError(
                f"unknown airframe {airframe_id!r}; loaded: {list(self.airframe_ids)}"
            ) from None

    def fixed_region(self, policy: Policy) -> int | None:
        sel = policy.region_selection
        if isinstance(sel, AltitudeBands):
            return None
        return self.regions.index(sel.region)
