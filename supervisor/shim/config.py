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
    autopilot = "px4"                            # or "sim"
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
"""

from __future__ import annotations

import argparse
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from supervisor.arguments import endpoint, input_file, number_in, principal_key
from supervisor.shim.node import ZenohSettings
from supervisor.shim.watchdog import WatchdogConfig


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
        if self.autopilot not in ("sim", "px4"):
            raise ValueError(f"unknown autopilot {self.autopilot!r} (sim or px4)")
        if self.zenoh.mode not in ("peer", "client"):
            raise ValueError(f"zenoh mode {self.zenoh.mode!r}: peer or client")


_SCALARS = {f.name for f in fields(ShimSettings)} - {
    "zenoh", "key_files", "operators", "interlocks"
}  # fmt: skip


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
        if name == "zenoh" and isinstance(value, dict):
            z = settings.zenoh
            z.mode = str(value.get("mode", z.mode))
            z.connect = list(value.get("connect", z.connect))
            z.listen = list(value.get("listen", z.listen))
            z.multicast_scouting = bool(value.get("multicast_scouting", z.multicast_scouting))
            if "config_file" in value:
                z.config_file = str((base / str(value["config_file"])).expanduser())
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
        choices=["sim", "px4"],
        help="sim: publish fleetsafe/sim/<id>/setpoint; px4: MAVLink (default sim)",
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
    settings.validate()
    return settings
