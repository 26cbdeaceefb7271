"""From a fleet config to the core's objects: cap model, fleet and detection state, timeouts.

Profiles are loaded (and force caps precomputed) once, here, before any message is served.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass

from profiles import loading
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.state import DetectionState, FleetState, Source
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


# Allocations of container objects (net of those freed) between two youngest-generation
# collections; CPython's default is 700. Nearly everything the loop makes per input (tuples,
# lists, the inputs' values) is freed by its reference count within an iteration, so at the
# default a collection ran ~50 times a second at 1,000 drones and walked only what was alive at
# that moment: 500-800 collections over a 16 s `fleetsafe bench e2e --drones 1000` run took
# 540-690 ms in all (~4 % of the process), with pauses up to 22 ms. At 20,000: 1-2 collections,
# 11-22 ms in all (status `gc`, 18 Dec, issue 20). Reference cycles, which only a collection
# frees, are rare here; each waits at most 20,000 allocations.
GEN0_THRESHOLD = 20_000


def freeze_startup_heap() -> None:
    """Once serving starts: move every object built so far (modules, profiles and their force
    tables, the state arrays' wrappers, zenoh's entities) out of the garbage collector's view
    (`gc.freeze`). They live as long as the process, and a full collection no longer walks
    them: at 500 drones its longest pause fell from 161 ms to 36 ms, and a pause that long
    delays one iteration by as much, enough to make every drone's pose look stale (issue 20).
    Objects made later are collected as before, the youngest generation after GEN0_THRESHOLD
    allocations rather than CPython's 700 (see there)."""
    gc.freeze()
    _, gen1, gen2 = gc.get_threshold()
    gc.set_threshold(GEN0_THRESHOLD, gen1, gen2)
