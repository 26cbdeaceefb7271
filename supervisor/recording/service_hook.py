"""`open_sink(config)`: the recorder for a fleet config, as `fleetsafe run` asks for it.

The session record is built the way the service builds its own state (supervisor.service.setup),
and the profile, body-region and policy files are attached byte for byte with their hashes.
"""

from __future__ import annotations

from typing import Any

from profiles import loading
from supervisor.core.clock import Clock
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder
from supervisor.recording.session import Artifact, SessionInfo


def recorder_config(fleet_config: Any) -> RecorderConfig:
    """The fleet config's `[recording]` section as a RecorderConfig (unknown keys refused)."""
    return RecorderConfig.model_validate(fleet_config.recording.model_dump(exclude_none=True))


def artifacts(fleet_config: Any) -> list[Artifact]:
    regions = loading.load_body_regions_with_hash()
    policy = loading.load_policy_with_hash(fleet_config.policy, regions.model)
    arts = [
        Artifact.from_loaded("body_regions", "body_regions", regions),
        Artifact.from_loaded("policy", policy.model.id, policy),
    ]
    refs = list(dict.fromkeys(d.airframe for d in fleet_config.drones)) or ["cognifly-carbon"]
    for ref in refs:
        a = loading.load_airframe_with_hash(ref)
        arts.append(Artifact.from_loaded("airframe", a.model.id, a))
    return arts


def open_sink(fleet_config: Any, loaded: Any = None, clock: Clock | None = None) -> Recorder:
    """A started Recorder for `fleet_config` (a supervisor.service.config.FleetConfig).
    Pass the service's `setup.Loaded` to skip recomputing the cap model."""
    from supervisor.service import setup

    loaded = loaded or setup.load_model(fleet_config)
    session = SessionInfo.from_core(
        fleet_config.supervisor_id,
        loaded.model,
        setup.new_fleet(fleet_config, loaded),
        setup.new_detections(fleet_config),
        loaded.timeouts,
        artifacts(fleet_config),
        fleet_config.model_dump(mode="json"),
    )
    config = recorder_config(fleet_config)
    return Recorder(config, session, clock=clock, placement=config.writer)
