"""The fleet config: a TOML file validated into frozen models, with embedded defaults.

`load_config(None)` reads the embedded `supervisor/data/fleet.toml`; a user file replaces it
(sections it omits take the models' defaults). Errors name the file, the field and what was
wrong, in one style: `file: field.path[index]: reason`, e.g.
`fleet.toml: timeouts.pose_s: Input should be greater than 0.005 (got 0.001)` or
`fleet.toml: drones[2].id: 'd1' is also drones[0].id`. The `[recording]` section is validated
here too, against the recorder's own model, so that its typos are found before anything starts.
"""

from __future__ import annotations

import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from supervisor.arguments import endpoint_problem
from supervisor.wire.keys import ID_PATTERN, NAMESPACE_PATTERN
from supervisor.wire.rmw_zenoh import MAX_DOMAIN_ID, Distro

EMBEDDED = "fleet.toml"

Seconds = Annotated[float, Field(gt=0.005, le=60.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
XY = tuple[Finite, Finite]


def _endpoint(text: str) -> str:
    problem = endpoint_problem(text)
    if problem:
        raise ValueError(problem)
    return text


Endpoint = Annotated[str, AfterValidator(_endpoint)]


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class DroneConfig(Frozen):
    id: str = Field(pattern=ID_PATTERN)
    airframe: str = Field(default="cognifly-carbon", min_length=1, description="id or TOML path")
    codec: Literal["json", "ros2", "rmw_zenoh"] = "json"
    ros_namespace: str | None = Field(default=None, pattern=NAMESPACE_PATTERN)
    # rmw_zenoh only: ROS_DOMAIN_ID (default 0) and distribution (default jazzy; humble has no
    # type hashes in its keys)
    ros_domain_id: int | None = Field(default=None, ge=0, le=MAX_DOMAIN_ID)
    ros_distro: Distro | None = None
    key_file: Path | None = Field(default=None, description="HMAC key: sign outputs when set")

    @model_validator(mode="after")
    def _namespace(self) -> DroneConfig:
        if self.codec in ("ros2", "rmw_zenoh") and self.ros_namespace is None:
            raise ValueError(f"ros_namespace: required when codec = '{self.codec}'")
        if self.codec != "rmw_zenoh":
            for name in ("ros_domain_id", "ros_distro"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name}: only for codec = 'rmw_zenoh'")
        return self

    @property
    def domain_id(self) -> int:
        return 0 if self.ros_domain_id is None else self.ros_domain_id

    @property
    def distro(self) -> Distro:
        return self.ros_distro or "jazzy"


class SourceConfig(Frozen):
    id: str = Field(pattern=ID_PATTERN)
    timeout_s: Seconds = 0.5
    coverage_xy_m: tuple[XY, ...] | None = Field(
        default=None, min_length=3, description="polygon the source sees; omitted: everywhere"
    )
    required: bool = True


class TimeoutsConfig(Frozen):
    pose_s: Seconds = 0.2
    command_s: Seconds = 0.2
    detection_s: Seconds = 0.5


class ZenohConfig(Frozen):
    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[Endpoint, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[Endpoint, ...] = ()
    multicast_scouting: bool = False
    # A zenoh JSON5 file to start from: TLS certificates, user/password, a short lease, ACL
    # identity. mode, listen, connect and multicast_scouting above are laid over it.
    config_file: Path | None = None


class OperatorConfig(Frozen):
    """A principal allowed to stop the fleet: an operator, or an interlock (`release = false`)."""

    id: str = Field(pattern=ID_PATTERN)
    key_file: Path = Field(description="HMAC key (hex or raw, mode 600), apart from drone keys")
    release: bool = Field(default=True, description="may release stops (operators), or not")


class InterlockConfig(Frozen):
    """A facility interlock (`fleetsafe estop`) whose heartbeat guards a stop."""

    id: str = Field(pattern=ID_PATTERN, description="an operator id holding the interlock key")
    scope: Literal["fleet", "zone", "drone"] = "fleet"
    target: str | None = Field(default=None, pattern=ID_PATTERN, description="zone or drone id")
    action: Literal["hold", "land"] = "hold"
    timeout_s: Seconds = Field(default=0.5, description="heartbeat silence that applies it")

    @model_validator(mode="after")
    def _target(self) -> InterlockConfig:
        if (self.scope == "fleet") != (self.target is None):
            raise ValueError("target: a zone or drone id for scope zone or drone, none for fleet")
        return self


class StopsConfig(Frozen):
    """Operator and interlock stops (README "Stopping the fleet")."""

    operators: tuple[OperatorConfig, ...] = ()
    interlocks: tuple[InterlockConfig, ...] = ()
    land_speed_mps: Annotated[float, Field(ge=0.05, le=2.0)] = 0.3
    release_max_age_s: Seconds = Field(default=2.0, description="older releases are refused")

    @model_validator(mode="after")
    def _known(self) -> StopsConfig:
        ids = [o.id for o in self.operators]
        for k, il in enumerate(self.interlocks):
            if il.id not in ids:
                raise ValueError(f"interlocks[{k}].id: {il.id!r} is not in stops.operators")
        return self


class RecordingConfig(BaseModel):
    """The `[recording]` section. `directory` unset records nothing. Every other member
    belongs to the recorder (supervisor.recording.config.RecorderConfig: chunk size, rotation,
    signing key, ...) and is validated by it when the recorder opens."""

    model_config = ConfigDict(frozen=True, extra="allow")

    directory: Path | None = None


def _namespace_use(d: DroneConfig) -> str | None:
    """What must be unique about a drone's ROS namespace: its keys."""
    if d.ros_namespace is None or d.codec != "rmw_zenoh":
        return d.ros_namespace
    return f"{d.ros_namespace} (rmw_zenoh, ROS domain {d.domain_id})"


class FleetConfig(Frozen):
    supervisor_id: str = Field(default="sup-1", pattern=ID_PATTERN)
    policy: str = Field(default="default", min_length=1, description="policy id or TOML path")
    drones: tuple[DroneConfig, ...] = Field(default=(), max_length=100_000)
    sources: tuple[SourceConfig, ...] = ()
    timeouts: TimeoutsConfig = TimeoutsConfig()
    watchdog_hz: Annotated[float, Field(ge=1.0, le=1000.0)] = 50.0
    caps_interval_s: Seconds = Field(
        default=0.1, description="caps per drone at most this often unless the binding changes"
    )
    caps_keepalive_s: Seconds = Field(default=0.5, description="caps at least this often")
    hover_repeat_s: Seconds = Field(default=0.1, description="re-send hover/zero this often")
    max_future_s: Annotated[float, Field(ge=0.0, le=10.0)] = 0.5
    reject_log_interval_s: Annotated[float, Field(ge=0.0, le=3600.0)] = 5.0
    direct_commands: bool = Field(
        default=True,
        description="serve a command on the receive thread when the decision loop is idle",
    )
    zenoh: ZenohConfig = ZenohConfig()
    recording: RecordingConfig = RecordingConfig()
    stops: StopsConfig = StopsConfig()

    @model_validator(mode="after")
    def _unique(self) -> FleetConfig:
        for section, member, values in (
            ("drones", "id", [d.id for d in self.drones]),
            ("sources", "id", [s.id for s in self.sources]),
            # rmw_zenoh drones in different ROS domains may share a namespace
            ("drones", "ros_namespace", [_namespace_use(d) for d in self.drones]),
        ):
            first: dict[str, int] = {}
            for k, value in enumerate(values):
                if value is None:
                    continue
                if value in first:
                    where = f"{section}[{first[value]}].{member}"
                    raise ValueError(f"{section}[{k}].{member}: {value!r} is also {where}")
                first[value] = k
        return self


class ConfigError(ValueError):
    pass


_PATH_IN_MESSAGE = re.compile(r"^([A-Za-z_][\w.\[\]]*): (.*)$", re.DOTALL)


def field_path(loc: tuple[int | str, ...]) -> str:
    """("drones", 0, "id") -> "drones[0].id": the one style of every config error."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else f".{part}" if out else str(part)
    return out


def _format(origin: str, exc: ValidationError, prefix: tuple[int | str, ...] = ()) -> str:
    lines = []
    for e in exc.errors():
        loc = field_path(prefix + tuple(e["loc"]))
        msg = e["msg"]
        if e["type"] == "value_error":  # our validators: a leading "field: " extends the path
            msg = msg.removeprefix("Value error, ")
            m = _PATH_IN_MESSAGE.match(msg)
            if m:
                inner, msg = m.group(1), m.group(2)
                loc = f"{loc}{'' if inner.startswith('[') or not loc else '.'}{inner}"
        elif e["type"] == "extra_forbidden":
            where = "docs/recording.md" if prefix == ("recording",) else "docs/service.md"
            msg = f"unknown field (a typo? every field is in {where})"
        value = e.get("input")
        scalar = "input" in e and not isinstance(value, dict | list | tuple)  # never a dump
        shown = scalar and e["type"] not in ("missing", "extra_forbidden")
        got = f" (got {value!r:.60})" if shown else ""
        lines.append(f"{origin}: {loc or '(top level)'}: {msg}{got}")
    return "\n".join(lines)


def _check_recording(config: FleetConfig, origin: str) -> None:
    """`[recording]` against the recorder's own model: its typos are errors now, not when the
    recorder opens."""
    from supervisor.recording.config import RecorderConfig

    try:
        RecorderConfig.model_validate(config.recording.model_dump(exclude_none=True))
    except ValidationError as exc:
        raise ConfigError(_format(origin, exc, ("recording",))) from None


def parse_config(data: dict[str, Any], origin: str = "<config>") -> FleetConfig:
    try:
        config = FleetConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format(origin, exc)) from None
    _check_recording(config, origin)
    return config


def load_config(path: str | Path | None = None) -> FleetConfig:
    if path is None:
        text = resources.files("supervisor").joinpath("data", EMBEDDED).read_text("utf-8")
        origin = f"<embedded {EMBEDDED}>"
    else:
        origin = str(path)
        try:
            text = Path(path).read_text("utf-8")
        except OSError as exc:
            raise ConfigError(f"{origin}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{origin}: not a TOML file: not UTF-8 (byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: not valid TOML: {exc}") from None
    return parse_config(data, origin)
