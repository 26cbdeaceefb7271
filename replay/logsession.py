"""Rebuild the supervisor's core from a log's `Session` record and attachments.

The cap model comes from the attached profile, body-region and policy files (their sha256 is
checked against the session record first), the fleet and detection state from the logged
fleet layout, sources and timeouts.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from typing import Any

from mcap.records import Attachment

from profiles.models import AirframeProfile, BodyRegionTable, Policy
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.stops.latch import LAND_SPEED_MPS, StopLatch


class SessionError(ValueError):
    """A log whose session cannot be rebuilt (missing or altered attachments)."""


def _parse(att: Attachment) -> dict[str, Any]:
    if att.media_type == "application/json":
        return dict(json.loads(att.data))
    return tomllib.loads(att.data.decode())


_MODELS: dict[tuple[tuple[str, str], ...], CapModel] = {}


@dataclass
class Core:
    model: CapModel
    fleet: FleetState
    detections: DetectionState
    timeouts: Timeouts
    session: Any  # the Session message
    # the operator-stop latch, rebuilt from the log's StopEvent records (replay/apply.py)
    stops: StopLatch = field(default_factory=StopLatch)
    land_speed_mps: float = LAND_SPEED_MPS  # the config's [stops] land_speed_mps


def verify_artifacts(session: Any, attachments: dict[str, Attachment]) -> list[str]:
    """Problems with the attached files: missing, or not matching their logged sha256."""
    problems = []
    for ref in session.artifacts:
        att = attachments.get(ref.name)
        if att is None:
            problems.append(f"attachment {ref.name} missing")
        elif hashlib.sha256(att.data).hexdigest() != ref.sha256:
            problems.append(f"attachment {ref.name} does not match its sha256 {ref.sha256[:12]}")
    return problems


def build_core(session: Any, attachments: dict[str, Attachment]) -> Core:
    problems = verify_artifacts(session, attachments)
    if problems:
        raise SessionError("; ".join(problems))
    frames: dict[str, AirframeProfile] = {}
    regions: BodyRegionTable | None = None
    policy: Policy | None = None
    for ref in session.artifacts:
        doc = _parse(attachments[ref.name])
        if ref.kind == "airframe":
            a = AirframeProfile.model_validate(doc)
            frames[a.id] = a
        elif ref.kind == "body_regions":
            regions = BodyRegionTable.model_validate(doc)
        elif ref.kind == "policy":
            policy = Policy.model_validate(doc)
    if not frames or regions is None or policy is None:
        raise SessionError("the log lacks an airframe, body-region or policy attachment")
    order = list(frames)
    missing = [d.airframe_id for d in session.drones if d.airframe_id not in frames]
    if missing:
        raise SessionError(f"drones fly airframes not attached: {missing}")
    key = tuple((ref.name, ref.sha256) for ref in session.artifacts)
    model = _MODELS.get(key)
    if model is None:  # the precompute root-solves every force cap: share it across files
        model = CapModel([frames[a] for a in order], regions, policy)
        if len(_MODELS) >= 8:
            _MODELS.clear()
        _MODELS[key] = model
    fleet = FleetState(
        [d.id for d in session.drones], [order.index(d.airframe_id) for d in session.drones]
    )
    sources = [
        Source(
            s.id,
            s.timeout_ns,
            tuple(zip(s.coverage_xy_m[0::2], s.coverage_xy_m[1::2], strict=True))
            if s.has_coverage
            else None,
            s.required,
        )
        for s in session.sources
    ]
    detections = DetectionState(sources, session.default_source_timeout_ns)
    timeouts = Timeouts(
        session.pose_timeout_ns, session.command_timeout_ns, session.detection_timeout_ns
    )
    core = Core(model, fleet, detections, timeouts, session)
    core.land_speed_mps = _land_speed_mps(session.config_json)
    return core


def _land_speed_mps(config_json: str) -> float:
    """The land speed the supervisor used (its config's `[stops]`), else the default."""
    try:
        speed = json.loads(config_json).get("stops", {}).get("land_speed_mps", LAND_SPEED_MPS)
    except (ValueError, AttributeError):
        return LAND_SPEED_MPS
    return float(speed) if isinstance(speed, int | float) else LAND_SPEED_MPS
