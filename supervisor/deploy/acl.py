"""`fleetsafe acl FLEET_CONFIG`: the zenoh `access_control` block for a fleet, default deny.

Every process is a *principal* `<role>-<id>` (`drone-d7`, `detector-cam-1`, `supervisor-sup-2`,
`observer-ops`, `router-r2`), identified by the router through its zenoh user name
(`--auth usrpwd`), the common name of its client certificate (`--auth tls`, mutual TLS), or both.
Grants (everything not listed is denied by the router, in both directions):

- drone d: put its own `pose` and `cmd_vel` (and the shim's status); subscribe to, and be sent,
  only its own `cmd_vel_limited` and `caps` (ROS 2 drones: `<ns>/odom`, `<ns>/cmd_vel` in,
  `<ns>/cmd_vel_limited` out);
- detector s: put `fleetsafe/detections/s` only;
- supervisor: subscribe to all inputs; the only publisher of limited commands and caps; its own
  liveliness token and status queryable, and the other supervisors' tokens (sharding);
- observer: read-only (subscribe to `fleetsafe/**`, query status, see liveliness);
- router: everything (router-to-router links of a mesh);
- operator o (`[stops] operators` with the release right): put stops and releases, and ask
  every holder what it latched (`fleetsafe stop/release/stops`);
- interlock i (`[stops] operators` without it, `fleetsafe estop`): put stops and its own
  heartbeat only;
- drones' shims and supervisors receive the stops, releases and heartbeats, answer the latched
  query on their own key and ask the others' (a restart reads the latch back). Nobody else may
  put a stop or a release: the envelope's MAC is checked by every holder as well.

The rules are checked where a message enters the router (ingress) and where it leaves it toward
a client (egress), so a message reaches a subscriber only if both faces allow it. Subscription
declarations under `fleetsafe/**` are passed to everyone: a zenoh client sends a publication
only toward subscribers it has been told of (measured: without them nothing is sent at all).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from supervisor.arguments import input_file, output_dir, output_file
from supervisor.service.config import ConfigError, FleetConfig, load_config
from supervisor.stops import envelope as stop_env
from supervisor.wire import keys

Role = Literal["drone", "detector", "supervisor", "observer", "router", "operator", "interlock"]
Auth = Literal["usrpwd", "tls", "both"]
INGRESS, EGRESS = "ingress", "egress"
PUT, SUB, QUERYABLE, QUERY, REPLY = (
    "put",
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
)
TOKEN, LIVE_SUB, LIVE_QUERY = (
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
ALL_MESSAGES = ["put", "delete", SUB, QUERYABLE, QUERY, REPLY, TOKEN, LIVE_SUB, LIVE_QUERY]
ALL_ALIVE = f"{keys.PREFIX}/supervisor/*/alive"
ALL_STATUS = f"{keys.PREFIX}/supervisor/*/status"
ALL_CAPS = f"{keys.PREFIX}/drone/*/{keys.CAPS}"
ALL_SHIM_STATUS = f"{keys.PREFIX}/shim/*/status"
STOP_INPUTS = [stop_env.STOP_KEY, stop_env.RELEASE_KEY, stop_env.ALL_HEARTBEATS]


@dataclass(frozen=True)
class Principal:
    role: Role
    id: str
    ros_namespace: str | None = None

    @property
    def name(self) -> str:
        return f"{self.role}-{self.id}"


Grant = tuple[str, list[str], list[str]]  # flow, messages, key expressions


def _drone(p: Principal) -> list[Grant]:
    d = p.id
    pub = [keys.pose(d), keys.cmd_vel(d), f"{keys.PREFIX}/shim/{d}/status"]
    recv = [keys.cmd_vel_limited(d), keys.caps(d)]
    if p.ros_namespace:
        pub += [keys.ros_odom(p.ros_namespace), keys.ros_cmd_vel(p.ros_namespace)]
        recv.append(keys.ros_cmd_vel_limited(p.ros_namespace))
    return [
        (INGRESS, [PUT], pub),
        (INGRESS, [SUB], recv),
        (EGRESS, [PUT], recv),
        *_stop_holder(f"shim-{d}"),
    ]


def _stop_holder(holder: str) -> list[Grant]:
    """A shim or supervisor: receives stops, answers for its latch, reads the others' back."""
    own = stop_env.latched_key(holder)
    return [
        (INGRESS, [SUB], STOP_INPUTS),
        (EGRESS, [PUT], STOP_INPUTS),
        (INGRESS, [QUERYABLE, REPLY], [own]),
        # asked with the wildcard (`fleetsafe stops`, a restart): the query's key expression
        # must fall within the rule's; it may still reply only on its own key
        (INGRESS, [QUERY], [stop_env.ALL_LATCHED]),
        (EGRESS, [QUERY, REPLY], [stop_env.ALL_LATCHED]),
    ]


def _operator(p: Principal) -> list[Grant]:
    if p.role == "interlock":
        return [(INGRESS, [PUT], [stop_env.STOP_KEY, stop_env.heartbeat_key(p.id)])]
    return [
        (INGRESS, [PUT], [stop_env.STOP_KEY, stop_env.RELEASE_KEY]),
        (INGRESS, [QUERY], [stop_env.ALL_LATCHED]),
        (EGRESS, [REPLY], [stop_env.ALL_LATCHED]),
    ]


def _supervisor(p: Principal, ros: Sequence[str]) -> list[Grant]:
    inputs = [keys.ALL_POSES, keys.ALL_COMMANDS, keys.ALL_DETECTIONS, ALL_SHIM_STATUS]
    inputs += [k for ns in ros for k in (keys.ros_odom(ns), keys.ros_cmd_vel(ns))]
    outputs = [keys.ALL_LIMITED, ALL_CAPS, *(keys.ros_cmd_vel_limited(ns) for ns in ros)]
    own_status, own_alive = keys.status(p.id), keys.alive(p.id)
    return [
        (INGRESS, [SUB], inputs),
        (EGRESS, [PUT], inputs),
        (INGRESS, [PUT], outputs),
        (INGRESS, [QUERYABLE, REPLY], [own_status]),
        (EGRESS, [QUERY], [own_status]),
        (INGRESS, [TOKEN], [own_alive]),
        (INGRESS, [LIVE_SUB, LIVE_QUERY], [ALL_ALIVE]),
        (EGRESS, [TOKEN, REPLY], [ALL_ALIVE]),
        *_stop_holder(f"supervisor-{p.id}"),
    ]


def _observer() -> list[Grant]:
    everything = [f"{keys.PREFIX}/**"]
    return [
        (INGRESS, [SUB, QUERY, LIVE_SUB, LIVE_QUERY], everything),
        (EGRESS, [PUT, REPLY, TOKEN], everything),
    ]


def _declarations(p: Principal, ros: Sequence[str]) -> Grant:
    """Which subscriptions the router tells this principal about. A zenoh client publishes only
    toward subscribers it knows of, so every publisher must be told; key expressions are no
    secret (a hostile client ignores them anyway), the data behind them is what the ACL guards."""
    extra: list[str] = []
    if p.role == "drone" and p.ros_namespace:
        extra = [keys.ros_odom(p.ros_namespace), keys.ros_cmd_vel(p.ros_namespace)]
    elif p.role == "supervisor":
        extra = [keys.ros_cmd_vel_limited(ns) for ns in ros]
    return (EGRESS, [SUB], [f"{keys.PREFIX}/**", *extra])


def grants(p: Principal, ros_namespaces: Sequence[str] = ()) -> list[Grant]:
    if p.role == "router":
        return [(flow, ALL_MESSAGES, ["**"]) for flow in (INGRESS, EGRESS)]
    if p.role == "drone":
        own = _drone(p)
    elif p.role == "detector":
        own = [(INGRESS, [PUT], [keys.detections(p.id)])]
    elif p.role == "supervisor":
        own = _supervisor(p, ros_namespaces)
    elif p.role in ("operator", "interlock"):
        own = _operator(p)
    else:
        own = _observer()
    return [*own, _declarations(p, ros_namespaces)]


def principals(
    config: FleetConfig,
    supervisors: Iterable[str] = (),
    observers: Iterable[str] = (),
    routers: Iterable[str] = (),
) -> list[Principal]:
    rmw = [d.id for d in config.drones if d.codec == "rmw_zenoh"]
    if rmw:  # no grants for rmw_zenoh's keys and tokens yet: they would all be denied
        raise ValueError(f"drones {rmw[:5]}: codec 'rmw_zenoh' is not supported by acl yet")
    out = [
        Principal("drone", d.id, d.ros_namespace if d.codec == "ros2" else None)
        for d in config.drones
    ]
    out += [Principal("detector", s.id) for s in config.sources]
    out += [Principal("supervisor", s) for s in (list(supervisors) or [config.supervisor_id])]
    out += [
        Principal("operator" if op.release else "interlock", op.id)
        for op in dict((op.id, op) for op in config.stops.operators).values()
    ]
    out += [Principal("observer", o) for o in observers]
    out += [Principal("router", r) for r in routers]
    for p in out:
        if not keys.valid_id(p.id):
            raise ValueError(f"{p.role} id {p.id!r} is not a valid key chunk")
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise ValueError("duplicate principal names")
    return out


def subject(p: Principal, auth: Auth) -> dict[str, Any]:
    s: dict[str, Any] = {"id": p.name}
    if auth in ("usrpwd", "both"):
        s["usernames"] = [p.name]
    if auth in ("tls", "both"):
        s["cert_common_names"] = [p.name]
    return s


def access_control(people: Sequence[Principal], auth: Auth = "usrpwd") -> dict[str, Any]:
    """The `access_control` block: one subject and one policy per principal."""
    ros = [p.ros_namespace for p in people if p.role == "drone" and p.ros_namespace]
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for p in people:
        ids = []
        for n, (flow, messages, key_exprs) in enumerate(grants(p, ros)):
            rid = f"{p.name}/{n}"
            rules.append(
                {
                    "id": rid,
                    "messages": messages,
                    "flows": [flow],
                    "permission": "allow",
                    "key_exprs": key_exprs,
                }
            )
            ids.append(rid)
        policies.append({"id": p.name, "rules": ids, "subjects": [p.name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [subject(p, auth) for p in people],
        "policies": policies,
    }


def write_credentials(people: Sequence[Principal], directory: Path) -> Path:
    """A random password per principal (`<name>.password`) and the router's dictionary."""
    directory.mkdir(parents=True, exist_ok=True)
    lines = []
    for p in people:
        password = secrets.token_urlsafe(24)
        _write_private(directory / f"{p.name}.password", password + "\n")
        lines.append(f"{p.name}:{password}\n")
    dictionary = directory / "usrpwd.dictionary"
    _write_private(dictionary, "".join(lines))
    return dictionary


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fleet_config", type=input_file, help="fleet config TOML")
    parser.add_argument(
        "--supervisor",
        action="append",
        default=[],
        metavar="ID",
        help="a supervisor (shard) id; default: the config's supervisor_id",
    )
    parser.add_argument(
        "--observer",
        action="append",
        default=[],
        metavar="ID",
        help="a read-only observer (subscribes to fleetsafe/**, queries status); repeatable",
    )
    parser.add_argument(
        "--router",
        action="append",
        default=[],
        metavar="ID",
        help="a router of a mesh (granted everything)",
    )
    parser.add_argument(
        "--auth",
        choices=["usrpwd", "tls", "both"],
        default="usrpwd",
        help="identify principals by user name, certificate CN, or both",
    )
    parser.add_argument("-o", "--output", type=output_file, help="write here (default: stdout)")
    parser.add_argument(
        "--credentials-dir",
        type=output_dir,
        metavar="DIR",
        help="also write a password per principal and usrpwd.dictionary",
    )


def run(args: argparse.Namespace) -> int:
    try:
        config = load_config(args.fleet_config)
        people = principals(config, args.supervisor, args.observer, args.router)
    except (ConfigError, ValueError) as exc:
        print(f"fleetsafe acl: {exc}", file=sys.stderr)
        return 2
    block = access_control(people, args.auth)
    head = (
        f"// zenoh access control for {args.fleet_config.name}, written by `fleetsafe acl`"
        f"\n// principals identified by {args.auth}: {len(people)}\n"
    )
    text = head + json.dumps({"access_control": block}, indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text, "utf-8")
        print(f"fleetsafe acl: wrote {args.output} ({len(people)} principals)", file=sys.stderr)
    if args.credentials_dir is not None:
        dictionary = write_credentials(people, args.credentials_dir)
        print(f"fleetsafe acl: wrote {dictionary} and one .password per principal", file=sys.stderr)
    return 0
