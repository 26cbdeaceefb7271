"""The scenario file format `fleetsafe-scenario/1`: validated, frozen pydantic models.

A scenario is a situation and the expectations it must meet. The situation is either recorded
logs (`[log]`, re-decided through today's core, or checked as logged) or generated: drones
flying waypoint missions, people walking paths, detection sources with their rate, latency,
coverage and faults, pose dropouts and extra zones, all in the world frame (x, y on the floor
plan, z up, metres). The policy is the project's own `profiles.models.Policy`: a shipped id, a
path, or an inline table, so every policy field (today's and later ones) works in a scenario.
Field meanings and an example: README.md ("Replay-driven tests") and docs/scenarios.md.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from profiles.models import Policy, Zone

FORMAT = "fleetsafe-scenario/1"

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
XY = tuple[Finite, Finite]
XYZ = tuple[Finite, Finite, Finite]
Ident = Annotated[str, Field(pattern=r"^[A-Za-z0-9_\-]+$", max_length=64)]


class Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------- the situation


class DroneSpec(Frozen):
    """One drone (or `count` of them, offset by `spacing_m` each, ids `<id>-00`, `<id>-01`...)
    flying its waypoints in order at `cruise_mps` (the planner's command), then back again
    (`loop`) or hovering at the last one."""

    id: Ident
    airframe: str = Field(default="cognifly-carbon", min_length=1, description="id or path")
    start_m: XYZ
    waypoints_m: tuple[XYZ, ...] = Field(default=(), max_length=1000)
    cruise_mps: Annotated[float, Field(gt=0.0, le=40.0, allow_inf_nan=False)] = 3.0
    loop: bool = True
    count: Annotated[int, Field(ge=1, le=10_000)] = 1
    spacing_m: XYZ = (0.0, 1.0, 0.0)
    supervisor: Ident | None = Field(default=None, description="which supervisor decides it")


class PersonSpec(Frozen):
    """A person walking `path_m` (floor xy) at `speed_mps`, back and forth; present from
    `appear_s` to `leave_s`. `height_m` is their real height; a detector reports it only when
    `height_reported`."""

    id: Ident
    path_m: tuple[XY, ...] = Field(min_length=1, max_length=1000)
    speed_mps: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = 1.0
    height_m: Annotated[float, Field(gt=0.3, le=2.5, allow_inf_nan=False)] = 1.75
    height_reported: bool = True
    appear_s: NonNeg = 0.0
    leave_s: NonNeg | None = None


class FaultSpec(Frozen):
    """A detection source's fault from `start_s` to `end_s`: `dropout` (no frames), `freeze`
    (the last frame re-sent unchanged, its stamp too) or `delay` (frames `delay_s` late)."""

    kind: Literal["dropout", "freeze", "delay"]
    start_s: NonNeg
    end_s: NonNeg
    delay_s: Annotated[float, Field(ge=0.0, le=60.0, allow_inf_nan=False)] = 0.0

    @model_validator(mode="after")
    def _ordered(self) -> FaultSpec:
        if not self.end_s > self.start_s:
            raise ValueError(f"end_s: must be greater than start_s {self.start_s:g}")
        if self.kind == "delay" and self.delay_s <= 0.0:
            raise ValueError("delay_s: a delay fault needs delay_s > 0")
        return self


class SourceSpec(Frozen):
    """A person detector: frames at `rate_hz`, each `latency_s` old on arrival, of every person
    inside `coverage_xy_m` (everywhere when omitted), positions with Gaussian noise of
    `position_sigma_m` (also reported as each person's uncertainty)."""

    id: Ident
    rate_hz: Annotated[float, Field(gt=0.0, le=1000.0, allow_inf_nan=False)] = 10.0
    latency_s: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = 0.03
    timeout_s: Annotated[float, Field(gt=0.005, le=60.0, allow_inf_nan=False)] = 0.5
    coverage_xy_m: tuple[XY, ...] | None = Field(default=None, min_length=3)
    required: bool = True
    position_sigma_m: Annotated[float, Field(ge=0.0, le=5.0, allow_inf_nan=False)] = 0.1
    faults: tuple[FaultSpec, ...] = ()


class PoseDropout(Frozen):
    """No pose from `drone` (an id, or a `count` drone's expanded id) from `start_s` to
    `end_s`."""

    drone: Ident
    start_s: NonNeg
    end_s: NonNeg

    @model_validator(mode="after")
    def _ordered(self) -> PoseDropout:
        if not self.end_s > self.start_s:
            raise ValueError(f"end_s: must be greater than start_s {self.start_s:g}")
        return self


class Timeouts(Frozen):
    """Input timeouts, as in the fleet config's `[timeouts]`."""

    pose_s: Annotated[float, Field(gt=0.005, le=60.0, allow_inf_nan=False)] = 0.2
    command_s: Annotated[float, Field(gt=0.005, le=60.0, allow_inf_nan=False)] = 0.2
    detection_s: Annotated[float, Field(gt=0.005, le=60.0, allow_inf_nan=False)] = 0.5


class SupervisorSpec(Frozen):
    """A supervisor of its own (a shard): its own state and log, for the drones naming it."""

    id: Ident


class LogSource(Frozen):
    """Recorded logs (paths relative to the scenario file). `recomputed`: every logged instant
    re-decided through today's core under this scenario's policy, airframes and regions (the
    logged ones where not given); `logged`: the expectations judge the decisions as recorded."""

    paths: tuple[str, ...] = Field(min_length=1)
    decisions: Literal["recomputed", "logged"] = "recomputed"


# --------------------------------------------------------------------------- expectations


class _Check(Frozen):
    name: str | None = Field(default=None, max_length=200, description="shown in reports")


class ForceLimit(_Check):
    """While the contact-force cap binds, the contact force predicted at the output speed is
    at most `max_fraction` of the body region's limit (supervisor/core/force_limit.py)."""

    check: Literal["force_limit"]
    max_fraction: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 1.0
    regions: tuple[str, ...] = Field(default=(), description="only these regions; () all")


class CapRespected(_Check):
    """No output above its cap: |limited velocity| <= cap on every row."""

    check: Literal["cap_respected"]


class HoverAfterStalePose(_Check):
    """A drone whose pose went stale is told to hover within `within_ticks` watchdog ticks
    of the moment its pose's age passed the pose timeout."""

    check: Literal["hover_after_stale_pose"]
    within_ticks: Annotated[int, Field(ge=0, le=1000)] = 1
    min_episodes: Annotated[int, Field(ge=0)] = 1


class ForceCapAfterSourceSilent(_Check):
    """After `source` last sent a fresh frame, every drone it covers is held to its force cap
    (binding force or stricter, the source named stale) within `within_s` (default: the
    source's timeout plus one watchdog tick)."""

    check: Literal["force_cap_after_source_silent"]
    source: Ident
    within_s: Annotated[float, Field(ge=0.0, le=60.0, allow_inf_nan=False)] | None = None
    min_episodes: Annotated[int, Field(ge=0)] = 1


class ZoneSpeed(_Check):
    """Inside `zone` (its polygon and z range, from the policy), the output speed is at most
    `max_mps`."""

    check: Literal["zone_speed"]
    zone: Ident
    max_mps: NonNeg
    min_rows: Annotated[int, Field(ge=0)] = 1


class ThroughputRatio(_Check):
    """Distance flown at the limited speed over distance at the commanded speed, fleet-wide
    (a throughput proxy): at least `min_ratio`."""

    check: Literal["throughput_ratio"]
    min_ratio: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class IdenticalToGolden(_Check):
    """Every decision identical, row by row, to those of a golden log (path relative to the
    scenario file)."""

    check: Literal["identical_to_golden"]
    golden: str = Field(min_length=1)


class AuditVerdict(_Check):
    """The scenario's log, audited (`fleetsafe audit`), gets one of `verdicts`."""

    check: Literal["audit_verdict"]
    verdicts: tuple[Literal["PASS", "WARN", "FAIL", "NO-EVIDENCE"], ...] = Field(
        default=("PASS",), min_length=1
    )


Expectation = Annotated[
    ForceLimit
    | CapRespected
    | HoverAfterStalePose
    | ForceCapAfterSourceSilent
    | ZoneSpeed
    | ThroughputRatio
    | IdenticalToGolden
    | AuditVerdict,
    Field(discriminator="check"),
]
CHECK_KINDS = (
    "force_limit",
    "cap_respected",
    "hover_after_stale_pose",
    "force_cap_after_source_silent",
    "zone_speed",
    "throughput_ratio",
    "identical_to_golden",
    "audit_verdict",
)


# --------------------------------------------------------------------------- the scenario


class Scenario(Frozen):
    format: Literal["fleetsafe-scenario/1"]
    name: str = Field(pattern=r"^[A-Za-z0-9_.\-]+$", max_length=120)
    description: str = ""
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    duration_s: Annotated[float, Field(gt=0.0, le=86_400.0, allow_inf_nan=False)] = 10.0
    rate_hz: Annotated[float, Field(ge=1.0, le=1000.0, allow_inf_nan=False)] = 50.0
    watchdog_hz: Annotated[float, Field(ge=1.0, le=1000.0, allow_inf_nan=False)] = 50.0
    start_ns: Annotated[int, Field(ge=0)] = 1_765_500_000_000_000_000
    policy: str | Policy | None = Field(default=None, description="id, path or inline table")
    regions: str | None = Field(default=None, description="body-region table path")
    airframes: dict[str, str] = Field(
        default_factory=dict, description="airframe id -> profile path (what-if of a log)"
    )
    zones: tuple[Zone, ...] = Field(default=(), description="added to the policy's zones")
    timeouts: Timeouts = Timeouts()
    log: LogSource | None = None
    supervisors: tuple[SupervisorSpec, ...] = ()
    drones: tuple[DroneSpec, ...] = Field(default=(), max_length=10_000)
    people: tuple[PersonSpec, ...] = Field(default=(), max_length=10_000)
    sources: tuple[SourceSpec, ...] = Field(default=(), max_length=100)
    pose_dropouts: tuple[PoseDropout, ...] = ()
    expect: tuple[Expectation, ...] = Field(default=(), max_length=1000)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        generated = self.drones or self.people or self.sources or self.pose_dropouts
        if self.log is not None and generated:
            raise ValueError(
                "log: a scenario is either recorded logs ([log]) or generated (drones, people, "
                "sources, pose_dropouts), not both"
            )
        if self.log is None and not self.drones:
            raise ValueError("drones: a generated scenario needs at least one drone (or [log])")
        if self.log is not None and self.zones:
            raise ValueError("zones: extra zones apply to generated scenarios only")
        for section, ids in (
            ("drones", [d.id for d in self.drones]),
            ("people", [p.id for p in self.people]),
            ("sources", [s.id for s in self.sources]),
            ("supervisors", [s.id for s in self.supervisors]),
        ):
            seen: dict[str, int] = {}
            for k, i in enumerate(ids):
                if i in seen:
                    raise ValueError(f"{section}[{k}].id: {i!r} is also {section}[{seen[i]}].id")
                seen[i] = k
        known_sup = {s.id for s in self.supervisors}
        for k, d in enumerate(self.drones):
            if d.supervisor is not None and d.supervisor not in known_sup:
                raise ValueError(
                    f"drones[{k}].supervisor: {d.supervisor!r} is not in supervisors "
                    f"{sorted(known_sup)}"
                )
        drone_ids = set(self.drone_ids())
        for k, p in enumerate(self.pose_dropouts):
            if p.drone not in drone_ids:
                raise ValueError(f"pose_dropouts[{k}].drone: no drone {p.drone!r}")
        source_ids = {s.id for s in self.sources}
        for k, e in enumerate(self.expect):
            if (
                isinstance(e, ForceCapAfterSourceSilent)
                and self.log is None
                and e.source not in source_ids
            ):
                raise ValueError(
                    f"expect[{k}].source: no source {e.source!r}; sources: {sorted(source_ids)}"
                )
        return self

    @classmethod
    def build(cls, **fields: Any) -> Scenario:
        """A scenario from keyword arguments (as in the file; `format` filled in), validated:
        `Scenario.build(name="aisle", drones=[{"id": "d", "start_m": [8, 2, 1.3]}])`."""
        return cls.model_validate({"format": FORMAT, **fields})

    def drone_ids(self) -> list[str]:
        """Every drone's id, `count` drones expanded."""
        out: list[str] = []
        for d in self.drones:
            out.extend([d.id] if d.count == 1 else [f"{d.id}-{k:02d}" for k in range(d.count)])
        return out
