"""What-if replay: re-decide every logged instant under changed inputs, row by row.

`Overrides` names what changes: the policy, some airframes (`ID=PATH`: the drones logged with
airframe ID fly the profile at PATH), the body-region table, or a fleet config (its policy,
each configured drone's airframe, its timeouts and detection sources). What is not overridden
stays as logged, so empty overrides reproduce the log exactly. A `WhatIfPass` sees each logged
decision beside its re-decided row and the state it was decided on; the report
(`replay.whatif_report`) and the scenario runner's log source read it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from profiles.loading import load_airframe, load_policy
from profiles.models import AirframeProfile, BodyRegionTable, Policy
from replay.logsession import Core
from replay.recompute import LogReplay, Recomputed, Visitor
from supervisor.arguments import UsageError
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.inputs import Detections
from supervisor.core.state import NEVER, DetectionState, FleetState, Source
from supervisor.service.config import FleetConfig


@dataclass(frozen=True)
class Overrides:
    policy: Policy | None = None
    airframes: dict[str, AirframeProfile] = field(default_factory=dict)  # logged id -> new
    regions: BodyRegionTable | None = None
    config: FleetConfig | None = None
    config_base: Path = Path(".")  # where the config's relative paths start

    @property
    def empty(self) -> bool:
        return (
            self.policy is None
            and not self.airframes
            and self.regions is None
            and self.config is None
        )


def override_core(core: Core, ov: Overrides) -> None:
    """Replace, in a freshly built core (before any input), what `ov` changes."""
    if ov.empty:
        return
    model = core.model
    frames: list[AirframeProfile] = list(model.airframes)
    unknown = sorted(set(ov.airframes) - set(model.airframe_ids))
    if unknown:
        raise UsageError(
            f"--airframe: {unknown} not flown in the log (its airframes: "
            f"{list(model.airframe_ids)})"
        )
    frames = [ov.airframes.get(a.id, a) for a in frames]
    index = core.fleet.airframe_index.copy()
    cfg = ov.config
    policy = ov.policy
    if cfg is not None:
        by_id = {d.id: d for d in cfg.drones}
        for row, drone_id in enumerate(core.fleet.ids):
            d = by_id.get(drone_id)
            if d is None:
                continue
            ref: str | Path = d.airframe
            if "/" in d.airframe or d.airframe.endswith(".toml"):
                ref = ov.config_base / d.airframe
            frame = load_airframe(ref)
            ids = [f.id for f in frames]
            if frame.id in ids:
                frames[ids.index(frame.id)] = frame
                index[row] = ids.index(frame.id)
            else:
                frames.append(frame)
                index[row] = len(frames) - 1
        if policy is None:
            pref: str | Path = cfg.policy
            if "/" in cfg.policy or cfg.policy.endswith(".toml"):
                pref = ov.config_base / cfg.policy
            policy = load_policy(pref, ov.regions or model.regions)
        t = cfg.timeouts
        core.timeouts = Timeouts(
            round(t.pose_s * 1e9), round(t.command_s * 1e9), round(t.detection_s * 1e9)
        )
        configured = {s.id: s for s in cfg.sources}
        sources = [
            Source(s.id, round(s.timeout_s * 1e9), s.coverage_xy_m, s.required) for s in cfg.sources
        ] + [s for s in core.detections.sources if s.id not in configured]
        core.detections = DetectionState(sources, core.timeouts.detection_ns)
    fleet = FleetState(core.fleet.ids, index.tolist())
    core.fleet = fleet
    core.model = CapModel(frames, ov.regions or model.regions, policy or model.policy)


@dataclass
class Row:
    """One logged decision and its re-decision, with the state it was decided on."""

    logged: Any  # the Decision record
    batch: Any  # the re-decided DecisionBatch (None: not re-decided)
    i: int  # the row in `batch`
    position_m: tuple[float, float, float]
    before: CapModel  # the logged model
    after: CapModel  # the model re-deciding
    airframe_before: int
    airframe_after: int


class WhatIfPass(Visitor):
    """Calls `on_row` for every logged decision, and `on_instant` at each batch with every
    source's freshest frame stamp, after overriding each new session's core."""

    def __init__(self, ov: Overrides, on_row: Callable[[Row], None]) -> None:
        self.ov = ov
        self.on_row = on_row
        self.errors: list[str] = []
        self.fresh: dict[str, int] = {}
        self.sources: dict[str, Source] = {}
        self._seen: set[int] = set()
        self._logged: dict[int, tuple[CapModel, Any]] = {}  # id(core) -> (model, index)
        self.on_instant: Callable[[int, dict[str, int]], None] | None = None
        self._last_batch: Any = None
        self.first: tuple[CapModel, CapModel, Timeouts] | None = None  # logged, new, timeouts

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        if error:
            self.errors.append(error)
        if core is None or id(core) in self._seen:
            return
        self._seen.add(id(core))
        self.fresh = {}  # a new session (another supervisor's log): its own inputs from here
        self._logged[id(core)] = (core.model, core.fleet.airframe_index.copy())
        override_core(core, self.ov)
        if self.first is None:
            self.first = (self._logged[id(core)][0], core.model, core.timeouts)
        for s in core.detections.sources:
            self.sources.setdefault(s.id, s)

    def on_input(self, kind: str, recv_ns: int, value: Any, core: Core) -> None:
        if kind == "detections" and isinstance(value, Detections):
            sid = value.source_id
            self.fresh[sid] = max(self.fresh.get(sid, int(NEVER)), min(value.stamp_ns, recv_ns))

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        if core is None:
            return
        batch = rec.batch if rec is not None else None
        if batch is not None and batch is not self._last_batch:
            self._last_batch = batch
            if self.on_instant is not None:
                self.on_instant(int(logged.stamp_ns), dict(self.fresh))
        before, index = self._logged[id(core)]
        fleet_row = int(logged.fleet_row)
        p = core.fleet.position_m[fleet_row]
        self.on_row(
            Row(
                logged,
                batch,
                int(logged.row),
                (float(p[0]), float(p[1]), float(p[2])),
                before,
                core.model,
                int(index[fleet_row]),
                int(core.fleet.airframe_index[fleet_row]),
            )
        )


def run_what_if(paths: list[Path], ov: Overrides, on_row: Callable[[Row], None]) -> WhatIfPass:
    v = WhatIfPass(ov, on_row)
    LogReplay(paths).run(v)
    return v


def speed(v: Any) -> float:
    return float(np.sqrt(v.x * v.x + v.y * v.y + v.z * v.z))
