"""From a fleet config to the core's objects: cap model, fleet and detection state, timeouts.

Profiles are loaded (and force caps precomputed) once, here, before any message is served.
"""

from __future__ import annotations

from dataclasses import dataclass

from profiles import loading
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.heap import GEN0_THRESHOLD as GEN0_THRESHOLD  # re-exported: service, shards
from supervisor.heap import freeze_startup_heap as freeze_startup_heap
from supervisor.service.config import FleetConfig

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Loaded:
    model: CapModel
    timeouts: Timeouts
    airframe_index: tuple[int, ...]  # per drone, into model.airframes
    hashes: dict[str, str]  # "airframe:<id>", "policy:<id>", "body_regions" -> sha256


def _ns(seconds: float) -> int:
    return round(seconds * NS_PER_S)


def load_model(config: FleetConfig) -> Loaded:
    regions = loading.load_body_regions_with_hash()
    policy = loading.load_policy_with_hash(config.policy, regions.model)
    refs = list(dict.fromkeys(d.airframe for d in config.drones)) or ["cognifly-carbon"]
    airframes = [loading.load_airframe_with_hash(r) for r in refs]
    model = CapModel([a.model for a in airframes], regions.model, policy.model)
    by_ref = {r: i for i, r in enumerate(refs)}
    hashes = {"body_regions": regions.sha256, f"policy:{policy.model.id}": policy.sha256}
    hashes.update({f"airframe:{a.model.id}": a.sha256 for a in airframes})
    t = config.timeouts
    return Loaded(
        model=model,
        timeouts=Timeouts(_ns(t.pose_s), _ns(t.command_s), _ns(t.detection_s)),
        airframe_index=tuple(by_ref[d.airframe] for d in config.drones),
        hashes=hashes,
    )


def new_fleet(config: FleetConfig, loaded: Loaded) -> FleetState:
    return FleetState([d.id for d in config.drones], loaded.airframe_index)


def new_detections(config: FleetConfig) -> DetectionState:
    sources = [Source(s.id, _ns(s.timeout_s), s.coverage_xy_m, s.required) for s in config.sources]
    return DetectionState(sources, default_timeout_ns=_ns(config.timeouts.detection_s))
