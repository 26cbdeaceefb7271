"""What a log needs to be audited on its own: the fleet layout, sources, timeouts, and the
profile, body-region and policy files in force (attached, with their content hashes)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from profiles.loading import Loaded
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.recording import schemas

TOML = "application/toml"
JSON = "application/json"


@dataclass(frozen=True)
class Artifact:
    """One file in force, attached to every log file. kind: airframe | body_regions | policy |
    config."""

    kind: str
    name: str
    media_type: str
    data: bytes
    source: str = ""

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.data).hexdigest()

    @property
    def attachment_name(self) -> str:
        ext = "toml" if self.media_type == TOML else "json"
        return f"{self.kind}/{self.name}.{ext}"

    @classmethod
    def from_loaded(cls, kind: str, name: str, loaded: Loaded[Any]) -> Artifact:
        """The exact bytes `profiles.loading` hashed (shipped or on disk)."""
        src = loaded.source
        if src.startswith("package:"):
            pkg, _, rel = src[len("package:") :].partition("/")
            data = resources.files(pkg).joinpath(rel).read_bytes()
        else:
            data = Path(src).read_bytes()
        art = cls(kind, name, TOML, data, src)
        if art.sha256 != loaded.sha256:
            raise ValueError(f"{src} changed since it was loaded")
        return art


def artifacts_from_model(model: CapModel) -> list[Artifact]:
    """JSON dumps of the models in force, for a service that did not load them from files."""

    def dump(kind: str, name: str, m: Any) -> Artifact:
        return Artifact(kind, name, JSON, m.model_dump_json().encode(), "model_dump_json")

    arts = [dump("airframe", a.id, a) for a in model.airframes]
    arts.append(dump("body_regions", "body_regions", model.regions))
    arts.append(dump("policy", model.policy.id, model.policy))
    return arts


@dataclass(frozen=True)
class SessionInfo:
    supervisor_id: str
    drone_ids: tuple[str, ...]
    airframe_ids: tuple[str, ...]  # per drone, in fleet order
    sources: tuple[Source, ...]
    default_source_timeout_ns: int
    timeouts: Timeouts
    artifacts: tuple[Artifact, ...]
    config: dict[str, Any] = field(default_factory=dict)
    supervisor_version: str = ""

    @classmethod
    def from_core(
        cls,
        supervisor_id: str,
        model: CapModel,
        fleet: FleetState,
        detections: DetectionState,
        timeouts: Timeouts,
        artifacts: Sequence[Artifact] | None = None,
        config: dict[str, Any] | None = None,
    ) -> SessionInfo:
        from supervisor import __version__

        arts = list(artifacts) if artifacts is not None else artifacts_from_model(model)
        kinds = {a.kind for a in arts}
        if not {"airframe", "body_regions", "policy"} <= kinds:
            raise ValueError(f"artifacts must include airframe, body_regions, policy: {kinds}")
        return cls(
            supervisor_id=supervisor_id,
            drone_ids=fleet.ids,
            airframe_ids=tuple(model.airframe_ids[int(i)] for i in fleet.airframe_index),
            sources=tuple(detections.sources),
            default_source_timeout_ns=detections.default_timeout_ns,
            timeouts=timeouts,
            artifacts=tuple(arts),
            config=dict(config or {}),
            supervisor_version=__version__,
        )

    def message(
        self,
        session_id: str,
        file_seq: int,
        start_ns: int,
        recorder_json: str,
        prev_file: str,
        prev_hash: bytes,
    ) -> Any:
        m = schemas.SessionMsg(
            session_id=session_id,
            file_seq=file_seq,
            supervisor_id=self.supervisor_id,
            supervisor_version=self.supervisor_version,
            config_json=json.dumps(self.config, sort_keys=True, default=str),
            default_source_timeout_ns=self.default_source_timeout_ns,
            pose_timeout_ns=self.timeouts.pose_ns,
            command_timeout_ns=self.timeouts.command_ns,
            detection_timeout_ns=self.timeouts.detection_ns,
            prev_file=prev_file,
            prev_chain_sha256=prev_hash,
            start_ns=start_ns,
            recorder_config_json=recorder_json,
            marks_drops=True,
        )
        for d, a in zip(self.drone_ids, self.airframe_ids, strict=True):
            m.drones.add(id=d, airframe_id=a)
        for s in self.sources:
            spec = m.sources.add(id=s.id, timeout_ns=s.timeout_ns, required=s.required)
            if s.coverage_xy_m is not None:
                spec.has_coverage = True
                spec.coverage_xy_m.extend(c for xy in s.coverage_xy_m for c in xy)
        for art in self.artifacts:
            m.artifacts.add(
                kind=art.kind,
                name=art.attachment_name,
                media_type=art.media_type,
                sha256=art.sha256,
                source=art.source,
            )
        return m
