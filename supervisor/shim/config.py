"""The shim's settings: defaults, then a TOML file, then command-line flags.

The file is either a shim file with a `[shim]` table, or the fleet config: its `[[drones]]`
entry whose `id` is this drone may name `key_file` (or `key_files`), and its `[stops]`
operators (and fleet- or this-drone interlocks) are the shim's. Keys live in those files on
the drone, never in the repository or in the config itself. Example shim file:

    [shim]
    drone_id = "d7"
    key_files = ["/etc/fleetsafe/keys/d7.key"]   # current key first, then one being rotated
    ttl_ms = 250
    tick_hz = 20
    max_age_ms = 500
    max_future_ms = 100
    autopilot = "px4"                            # or "sim", or "px4-zenoh"
    mavlink = "udpin:0.0.0.0:14540"
    [shim.zenoh]
    mode = "client"
    connect = ["tcp/10.0.0.2:7447"]
    [[shim.operators]]                           # who may stop (and release) this drone
    id = "alice"
    key_file = "/etc/fleetsafe/keys/operator-alice.key"
    [[shim.operators]]
    id = "door-1"                                # an interlock: may stop, not release
    key_file = "/etc/fleetsafe/keys/interlock-door-1.key"
    release = false
    [[shim.interlocks]]                          # watched from start: silence stops the drone
    id = "door-1"
    scope = "fleet"                              # or "drone" (this drone); zone: learned
    action = "hold"
    timeout_ms = 500

With `autopilot = "px4-zenoh"` the shim opens a second session, `[shim.vehicle_zenoh]` (default:
client of the companion's own router on tcp/127.0.0.1:7447), and reads `px4_domain_id`,
`px4_namespace`, `fleet_loss_ms`, `px4_discovery_s` and `px4_trust_type_hashes` (docs/shim.md).
"""

from __future__ import annotations

import argparse
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from supervisor.arguments import endpoint, input_file, number_in, principal_key
from supervisor.shim.node import ZenohSettings
from supervisor.shim.watchdog import WatchdogConfig

AUTOPILOTS = ("sim", "px4", "px4-zenoh")
MAX_DOMAIN_ID = 232  # PX4's ZENOH_DOMAIN_ID and ROS_DOMAIN_ID range
_NAMESPACE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*)?$")


def _vehicle_zenoh() -> ZenohSettings:
    """The vehicle's own router on the companion computer, as PX4's client reaches it."""
    return ZenohSettings(mode="client", connect=["tcp/127.0.0.1:7447"], multicast_scouting=False)


@dataclass
class ShimSettings:
    drone_id: str = ""
    key_files: list[str] = field(default_factory=list)
    insecure_no_auth: bool = False
    allow_open_key_permissions: bool = False
    ttl_ms: float = 250.0
    tick_hz: float = 20.0
    max_age_ms: float = 500.0
    max_future_ms: float = 100.0
    caps_hold_ms: float = 1000.0
    max_speed_mps: float | None = None
    max_yaw_rate_rps: float | None = None
    autopilot: str = "sim"
    mavlink: str = "udpin:0.0.0.0:14540"
    mavlink_baud: int = 921600
    target_system: int = 1
    world_yaw_deg: float = 0.0
    status_period_s: float = 0.5
    duration_s: float | None = None
    zenoh: ZenohSettings = field(default_factory=ZenohSettings)
    # px4-zenoh: PX4's own zenoh client, reached through the vehicle session
    px4_domain_id: int = 0
    px4_namespace: str = ""
    fleet_loss_ms: float = 500.0
    px4_discovery_s: float = 1.0
    px4_trust_type_hashes: bool = False
    vehicle_zenoh: ZenohSettings = field(default_factory=_vehicle_zenoh)
    # operator stops (docs: README "Stopping the fleet"): principals as (id, key file, release)
    operators: list[tuple[str, str, bool]] = field(default_factory=list)
    interlocks: list[dict[str, Any]] = field(default_factory=list)
    land_speed_mps: float = 0.3
    release_max_age_ms: float = 2000.0

    def watchdog_config(self) -> WatchdogConfig:
        return WatchdogConfig(
            ttl_ns=round(self.ttl_ms * 1e6),
            max_age_ns=round(self.max_age_ms * 1e6),
            max_future_ns=round(self.max_future_ms * 1e6),
            caps_hold_ns=round(self.caps_hold_ms * 1e6),
            max_speed_mps=self.max_speed_mps,
            max_yaw_rate_rps=self.max_yaw_rate_rps,
        )

    @property
    def world_yaw_rad(self) -> float:
        return math.radians(self.world_yaw_deg)

    def validate(self) -> None:
        if not self.drone_id:
            raise ValueError("no drone id (--drone-id or drone_id in the config)")
        if not self.key_files and not self.insecure_no_auth:
            raise ValueError("no key file: give --key-file, or --insecure-no-auth for a bench")
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"unknown autopilot {self.autopilot!r} (sim, px4 or px4-zenoh)")
        for name, z in (("zenoh", self.zenoh), ("vehicle_zenoh", self.vehicle_zenoh)):
            if z.mode not in ("peer", "client"):
                raise ValueError(f"{name} mode {z.mode!r}: peer or client")
        if self.autopilot == "px4-zenoh":
            self._validate_px4_zenoh()

    def _validate_px4_zenoh(self) -> None:
        d = self.px4_domain_id
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= MAX_DOMAIN_ID:
            raise ValueError(f"px4_domain_id {d!r}: an integer in 0..{MAX_DOMAIN_ID}")
        if not isinstance(self.px4_namespace, str) or not _NAMESPACE.match(
            self.px4_namespace.strip("/")
        ):
            raise ValueError(f"px4_namespace {self.px4_namespace!r}: ROS name chunks a/b")
        for name in ("fleet_loss_ms", "px4_discovery_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < 1e6:
                raise ValueError(f"{name} {v!r}: a positive number")
        if not self.vehicle_zenoh.connect and not self.vehicle_zenoh.config_file:
            raise ValueError("vehicle_zenoh: no connect endpoint for the vehicle's router")
        for name, z in (("zenoh", self.zenoh), ("vehicle_zenoh", self.vehicle_zenoh)):
            if z.multicast_scouting:
                raise ValueError(
                    f"px4-zenoh: turn {name}'s multicast scouting off (--no-multicast-scouting "
                    "or multicast_scouting = false): a scouting session can join another "
                    "vehicle's router, and PX4's keys carry no vehicle identity"
                )
        shared = set(self.vehicle_zenoh.connect) & set(self.zenoh.connect)
        if shared:
            raise ValueError(
                f"vehicle_zenoh connects to the fleet's endpoint {sorted(shared)}: PX4's keys "
                "carry no vehicle identity, so the vehicle session must reach the vehicle's "
                "own router (or its own domain on an isolated one), not the fleet's"
            )


_SCALARS = {f.name for f in fields(ShimSettings)} - {
    "zenoh", "vehicle_zenoh", "key_files", "operators", "interlocks"
}  # fmt: skip


def _apply_zenoh(z: ZenohSettings, value: dict[str, Any], base: Path) -> None:
    z.mode = str(value.get("mode", z.mode))
    z.connect = list(value.get("connect", z.connect))
    z.listen = list(value.get("listen", z.listen))
    z.multicast_scouting = bool(value.get("multicast_scouting", z.multicast_scouting))
    if "config_file" in value:
        z.config_file = str((base / str(value["config_file"])).expanduser())


def _operators(value: Any, base: Path) -> list[tuple[str, str, bool]]:
    if not isinstance(value, list):
        raise ValueError("shim.operators: a list of tables (id, key_file, release)")
    out = []
    for i, op in enumerate(value):
        if not isinstance(op, dict) or set(op) - {"id", "key_file", "release"}:
            raise ValueError(f"shim.operators[{i}]: id, key_file and release only")
        if not isinstance(op.get("id"), str) or not isinstance(op.get("key_file"), str):
            raise ValueError(f"shim.operators[{i}]: id and key_file are required strings")
        release = op.get("release", True)
        if not isinstance(release, bool):
            raise ValueError(f"shim.operators[{i}].release: true or false")
        out.append((op["id"], str((base / op["key_file"]).expanduser()), release))
    return out


def _interlocks(value: Any) -> list[dict[str, Any]]:
    if not isinstance(value, list):
        raise ValueError("shim.interlocks: a list of tables (id, scope, action, timeout_ms)")
    out = []
    for i, il in enumerate(value):
        if not isinstance(il, dict) or set(il) - {"id", "scope", "action", "timeout_ms"}:
            raise ValueError(f"shim.interlocks[{i}]: id, scope, action and timeout_ms only")
        if not isinstance(il.get("id"), str):
            raise ValueError(f"shim.interlocks[{i}].id: a string is required")
        if il.get("scope", "fleet") not in ("fleet", "drone"):
            raise ValueError(f"shim.interlocks[{i}].scope: fleet or drone")
        if il.get("action", "hold") not in ("hold", "land"):
            raise ValueError(f"shim.interlocks[{i}].action: hold or land")
        t = il.get("timeout_ms", 500)
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 < t <= 60_000:
            raise ValueError(f"shim.interlocks[{i}].timeout_ms: in (0, 60000]")
        out.append(il)
    return out


def _apply_table(settings: ShimSettings, table: dict[str, Any], base: Path) -> None:
    for name, value in table.items():
        if name in ("zenoh", "vehicle_zenoh") and isinstance(value, dict):
            _apply_zenoh(getattr(settings, name), value, base)
        elif name == "operators":
            settings.operators = _operators(value, base)
        elif name == "interlocks":
            settings.interlocks = _interlocks(value)
        elif name in ("key_files", "key_file"):
            paths = [value] if isinstance(value, str) else list(value)
            settings.key_files = [str((base / p).expanduser()) for p in paths]
        elif name in _SCALARS:
            setattr(settings, name, value)
        else:
            raise ValueError(f"unknown shim setting {name!r}")


def load_file(settings: ShimSettings, path: str) -> None:
    """Merge a shim file's `[shim]` table, or this drone's `[[drones]]` entry of a fleet config."""
    p = Path(path)
    with p.open("rb") as f:
        doc = tomllib.load(f)
    base = p.parent
    if "shim" in doc:
        _apply_table(settings, doc["shim"], base)
    for drone in doc.get("drones", []):
        if isinstance(drone, dict) and drone.get("id") == settings.drone_id:
            keys = drone.get("key_files", drone.get("key_file"))
            if keys is not None and not settings.key_files:
                _apply_table(settings, {"key_files": keys}, base)
    stops = doc.get("stops")
    if isinstance(stops, dict) and "shim" not in doc and not settings.operators:
        # the fleet config's operators, and its fleet- and drone-wide interlocks (a zone
        # interlock is learned from its first heartbeat, which carries the polygon)
        settings.operators = _operators(stops.get("operators", []), base)
        for il in stops.get("interlocks", []):
            if not isinstance(il, dict):
                continue
            scope, target = il.get("scope", "fleet"), il.get("target")
            if scope == "fleet" or (scope == "drone" and target == settings.drone_id):
                timeout_ms = float(il.get("timeout_s", 0.5)) * 1e3
                entry = {"id": il.get("id"), "scope": scope, "action": il.get("action", "hold"),
                         "timeout_ms": timeout_ms}  # fmt: skip
                settings.interlocks += _interlocks([entry])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # Defaults are ShimSettings' (so that a --config file can set them): None here means "not
    # given on the command line", and each help text states the default.
    a = parser.add_argument
    positive = number_in(0.0, low_open=True)
    a("--config", type=input_file, help="shim TOML ([shim] table) or the fleet config's drone")
    a("--drone-id", help="this drone's id (its key expressions are fleetsafe/drone/<id>/...)")
    a(
        "--key-file",
        action="append",
        dest="key_files",
        type=lambda t: str(input_file(t)),
        help="key file (hex or raw, mode 600); repeatable (current key first)",
    )
    a("--insecure-no-auth", action="store_true", default=None, help="accept unsealed commands")
    a(
        "--allow-open-key-permissions",
        action="store_true",
        default=None,
        help="accept key files readable by group or others (default: refused)",
    )
    a("--ttl-ms", type=positive, help="hover if no fresh valid command within this (default 250)")
    a("--tick-hz", type=number_in(1.0, 1000.0), help="autopilot setpoint rate (default 20)")
    a("--max-age-ms", type=positive, help="refuse stamps older than this (default 500)")
    a(
        "--max-future-ms",
        type=number_in(0.0),
        help="refuse stamps further ahead than this (default 100)",
    )
    a("--caps-hold-ms", type=positive, help="caps count as fresh this long (default 1000)")
    a(
        "--max-speed-mps",
        type=number_in(0.0),
        help="platform limit applied to every command (default: none)",
    )
    a(
        "--max-yaw-rate-rps",
        type=number_in(0.0),
        help="platform yaw-rate limit applied to every command (default: none)",
    )
    a(
        "--autopilot",
        choices=list(AUTOPILOTS),
        help="sim: publish fleetsafe/sim/<id>/setpoint; px4: MAVLink; px4-zenoh: PX4's own "
        "zenoh client through a second (vehicle) session (default sim)",
    )
    a("--mavlink", help="pymavlink connection (default udpin:0.0.0.0:14540)")
    a(
        "--mavlink-baud",
        type=number_in(1, integer=True),
        help="serial baud rate of a serial --mavlink (default 921600)",
    )
    a(
        "--target-system",
        type=number_in(1, 255, integer=True),
        help="PX4's MAVLink system id (default 1)",
    )
    a(
        "--world-yaw-deg",
        type=number_in(-360.0, 360.0),
        help="angle from east to world x, CCW (default 0: x east)",
    )
    a("--status-period-s", type=positive, help="status message period (default 0.5)")
    a("--duration-s", type=positive, help="stop after this long (tests, benches; default: never)")
    a("--zenoh-mode", choices=["peer", "client"], help="zenoh session mode (default peer)")
    a("--connect", action="append", type=endpoint, help="zenoh endpoint to connect to; repeatable")
    a("--listen", action="append", type=endpoint, help="zenoh endpoint to listen on; repeatable")
    a(
        "--no-multicast-scouting",
        action="store_true",
        default=None,
        help="turn zenoh's multicast scouting off (default: on)",
    )
    a(
        "--zenoh-config",
        type=lambda t: str(input_file(t)),
        help="zenoh JSON5 file to start from: TLS, user/password, lease (docs/shim.md)",
    )
    a(
        "--vehicle-connect",
        action="append",
        type=endpoint,
        help="px4-zenoh: the vehicle's own router; repeatable (default tcp/127.0.0.1:7447)",
    )
    a("--vehicle-zenoh-mode", choices=["peer", "client"], help="px4-zenoh (default client)")
    a(
        "--vehicle-zenoh-config",
        type=lambda t: str(input_file(t)),
        help="px4-zenoh: zenoh JSON5 file the vehicle session starts from",
    )
    a(
        "--px4-domain-id",
        type=number_in(0, MAX_DOMAIN_ID, integer=True),
        help="px4-zenoh: the vehicle's ZENOH_DOMAIN_ID (default 0)",
    )
    a("--px4-namespace", help="px4-zenoh: the vehicle's topic prefix, if any (default none)")
    a(
        "--fleet-loss-ms",
        type=positive,
        help="px4-zenoh: stop the offboard heartbeat after the fleet session has had no "
        "router or peer this long (default 500)",
    )
    a(
        "--px4-discovery-s",
        type=positive,
        help="px4-zenoh: wait this long for the vehicle's liveliness tokens (default 1)",
    )
    a(
        "--px4-trust-type-hashes",
        action="store_true",
        default=None,
        help="px4-zenoh: use a type hash from the vehicle's tokens even when it is not the "
        "layout this shim encodes (default: refuse to stream)",
    )
    a(
        "--operator-key",
        action="append",
        dest="operator_keys",
        type=principal_key,
        metavar="ID=PATH",
        help="an operator's key: obey its stops and releases; repeatable",
    )
    a(
        "--stop-only-key",
        action="append",
        dest="stop_only_keys",
        type=principal_key,
        metavar="ID=PATH",
        help="an interlock's key: obey its stops and heartbeats, never its releases; repeatable",
    )
    a("--land-speed-mps", type=number_in(0.05, 2.0), help="descent speed of a land stop (0.3)")
    a("-v", "--verbose", action="count", default=0, help="-v: info, -vv: debug (default: warnings)")


def from_args(args: argparse.Namespace) -> ShimSettings:
    settings = ShimSettings()
    if getattr(args, "drone_id", None):
        settings.drone_id = args.drone_id
    if getattr(args, "config", None):
        load_file(settings, args.config)
    for name in _SCALARS:
        value = getattr(args, name, None)
        if value is not None:
            setattr(settings, name, value)
    if args.key_files:
        settings.key_files = list(args.key_files)
    for name, release in (("operator_keys", True), ("stop_only_keys", False)):
        for op_id, path in getattr(args, name, None) or []:
            settings.operators.append((op_id, path, release))
    z = settings.zenoh
    if args.zenoh_mode:
        z.mode = args.zenoh_mode
    if args.connect:
        z.connect = list(args.connect)
    if args.listen:
        z.listen = list(args.listen)
    if args.no_multicast_scouting:
        z.multicast_scouting = False
    if getattr(args, "zenoh_config", None):
        z.config_file = args.zenoh_config
    v = settings.vehicle_zenoh
    if getattr(args, "vehicle_connect", None):
        v.connect = list(args.vehicle_connect)
    if getattr(args, "vehicle_zenoh_mode", None):
        v.mode = args.vehicle_zenoh_mode
    if getattr(args, "vehicle_zenoh_config", None):
        v.config_file = args.vehicle_zenoh_config
    settings.validate()
    return settings
