"""`fleetsafe init [DIR]`: a commented starter fleet config to edit, and on request the drones'
shim files with their keys and the router's access control with its credentials.

    fleetsafe init site/                       # site/fleet.toml
    fleetsafe init site/ --drones 6 --shim     # + site/keys/<id>.key, site/shim-<id>.toml,
                                               #   site/keys/operator-admin.key (stops)
    fleetsafe init site/ --acl                 # + site/acl.json5, site/credentials/

Nothing is overwritten unless `--force`. The fleet.toml written is validated by the same loader
as `fleetsafe run --config` before it is written.
"""

from __future__ import annotations

import argparse
import json
import secrets
import tomllib
from pathlib import Path

from supervisor.arguments import UsageError, number_in, output_dir
from supervisor.service.config import parse_config
from supervisor.shim.keys import write_key_file

FLEET_HEAD = """\
# fleetsafe fleet config, written by `fleetsafe init`. Run it with
#     fleetsafe run --config {path}
# Every field, its unit and its allowed range: docs/service.md ("Fleet config reference").
# Unknown fields are refused (a typo is an error, never silently ignored).

supervisor_id = "sup-1"       # this supervisor's id: fleetsafe/supervisor/<id>/status
policy = "default"            # a shipped policy id (`fleetsafe profiles`), or a policy TOML path
watchdog_hz = 50.0            # watchdog tick: stale pose -> hover, stale command -> zero

[timeouts]                    # an input older than this is stale, and the answer conservative
pose_s = 0.2                  # stale pose: the drone is told to hover
command_s = 0.2               # stale command: zero velocity instead of forwarding it
detection_s = 0.5             # default for sources that do not set their own

[zenoh]
mode = "peer"                 # peer, client (joins a router) or router
listen = ["{listen}"]
connect = []                  # e.g. ["tcp/10.0.0.2:7447"] to join a router
multicast_scouting = false    # on a shared network keep it off and name endpoints
# config_file = "zenoh.json5" # TLS, user/password, lease: docs/deploy.md

# A person detector: publishes fleetsafe/detections/<id>. Silence past timeout_s means a person
# may be anywhere the source covers, so those drones get the force cap. An empty list is a
# heartbeat ("looked, saw nobody").
[[sources]]
id = "{source}"
timeout_s = 0.5
# coverage_xy_m = [[0, 0], [30, 0], [30, 16], [0, 16]]   # omitted: it sees everywhere
"""

DRONE = """
[[drones]]
id = "{id}"                   # publishes fleetsafe/drone/{id}/pose and .../cmd_vel
airframe = "cognifly-carbon"  # a shipped airframe id (`fleetsafe profiles`), or a profile TOML
codec = "json"                # json, or ros2 (then ros_namespace = "robots/{id}")
{key}"""

STOPS = """
# Who may stop the fleet, a zone or a drone (`fleetsafe stop`), and release (README "Stopping
# the fleet"). Each operator has its own key, apart from the drone keys; an interlock
# (`fleetsafe estop`) is an operator with release = false.
[stops]
{operators}# interlocks = [{{ id = "door-1", scope = "fleet", timeout_s = 0.5 }}]
"""

FLEET_TAIL = """
[recording]
# directory = "logs"          # set (or `fleetsafe run --record DIR`) to write MCAP logs
# signing_key_file = "keys/recorder.key"   # HMAC-sign checkpoints (docs/recording.md)
"""

SHIM = """\
# The drone-side shim for {id}, written by `fleetsafe init`. Run it on the drone with
#     fleetsafe shim --config {path}
# Every setting: docs/shim.md. Command-line flags override this file.
[shim]
drone_id = "{id}"
key_files = ["{key}"]         # the same key as the fleet config's drones.key_file (mode 600)
ttl_ms = 250                  # hover if no fresh valid command within this
max_age_ms = 500              # refuse commands stamped longer ago than this
max_future_ms = 100           # ...or further ahead (clock skew allowance)
autopilot = "sim"             # sim, or px4 (pip install -e '.[px4]')
# mavlink = "udpin:0.0.0.0:14540"
[shim.zenoh]
mode = "peer"
connect = ["{connect}"]
[[shim.operators]]            # obey this operator's stops and releases, supervisor or not
id = "{operator}"
key_file = "{operator_key}"
"""


OPERATOR = "admin"
OPERATOR_KEY = f"operator-{OPERATOR}.key"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "directory",
        nargs="?",
        default=".",
        metavar="DIR",
        help="where to write (created if missing)",
    )
    parser.add_argument(
        "--drones",
        type=number_in(1, 1000, integer=True),
        default=3,
        help="drones d1..dN in the starter fleet",
    )
    parser.add_argument("--source", default="cam-1", help="the person detector's id")
    parser.add_argument(
        "--listen", default="tcp/127.0.0.1:7447", help="the supervisor's zenoh endpoint"
    )
    parser.add_argument(
        "--shim",
        action="store_true",
        help="also write a key per drone (keys/<id>.key, mode 600) and its shim-<id>.toml",
    )
    parser.add_argument(
        "--acl",
        action="store_true",
        help="also write the router's acl.json5 and credentials/ (`fleetsafe acl`)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite files that exist")


def fleet_text(path: Path, n_drones: int, source: str, listen: str, keys: Path | None) -> str:
    drones = []
    for k in range(n_drones):
        drone_id = f"d{k + 1}"
        key = (
            f'key_file = "{keys / f"{drone_id}.key"}"   # seal its outputs (HMAC)\n' if keys else ""
        )
        drones.append(DRONE.format(id=drone_id, key=key))
    head = FLEET_HEAD.format(path=path, listen=listen, source=source)
    operators = (
        f'operators = [{{ id = "{OPERATOR}", key_file = "{keys / OPERATOR_KEY}" }}]\n'
        if keys
        else f'# operators = [{{ id = "{OPERATOR}", key_file = "keys/{OPERATOR_KEY}" }}]\n'
    )
    return head + "".join(drones) + STOPS.format(operators=operators) + FLEET_TAIL


def _write(path: Path, text: str, written: list[Path]) -> None:
    path.write_text(text, "utf-8")
    written.append(path)


def _write_key(path: Path, written: list[Path]) -> None:
    """A new random key, created mode 600 (never readable by others, not even for a moment)."""
    path.unlink(missing_ok=True)  # --force: write_key_file refuses an existing file
    write_key_file(path, secrets.token_bytes(32))
    written.append(path)


def run(args: argparse.Namespace) -> int:
    directory = output_dir(args.directory)
    fleet = directory / "fleet.toml"
    keys_dir = (directory / "keys").resolve() if args.shim else None
    text = fleet_text(fleet, args.drones, args.source, args.listen, keys_dir)
    config = parse_config(tomllib.loads(text), str(fleet))  # what we write must load
    planned = [fleet]
    if args.shim:
        planned += [directory / f"shim-{d.id}.toml" for d in config.drones]
        planned += [directory / "keys" / f"{d.id}.key" for d in config.drones]
        planned += [directory / "keys" / OPERATOR_KEY]
    if args.acl:
        planned += [directory / "acl.json5"]
    clash = [p for p in planned if p.exists()]
    if clash and not args.force:
        raise UsageError(f"{clash[0]}: exists (pass --force to overwrite)")
    written: list[Path] = []
    if keys_dir is not None:
        keys_dir.mkdir(exist_ok=True)
        _write_key(keys_dir / OPERATOR_KEY, written)
        for d in config.drones:
            _write_key(keys_dir / f"{d.id}.key", written)
            shim = directory / f"shim-{d.id}.toml"
            body = SHIM.format(
                id=d.id, path=shim, key=keys_dir / f"{d.id}.key", connect=args.listen,
                operator=OPERATOR, operator_key=keys_dir / OPERATOR_KEY,
            )  # fmt: skip
            _write(shim, body, written)
    _write(fleet, text, written)
    if args.acl:
        from supervisor.deploy import acl

        people = acl.principals(config)
        block = acl.access_control(people)
        head = f"// zenoh access control for {fleet.name}, written by `fleetsafe init --acl`\n"
        _write(
            directory / "acl.json5",
            head + json.dumps({"access_control": block}, indent=2) + "\n",
            written,
        )
        dictionary = acl.write_credentials(people, directory / "credentials")
        written.append(dictionary)
    for path in written:
        print(f"fleetsafe init: wrote {path}")
    print(f"next: fleetsafe run --config {fleet}")
    if keys_dir is not None:
        print(f"      fleetsafe stop --fleet --reason test --operator-key "
              f"{OPERATOR}={keys_dir / OPERATOR_KEY}")  # fmt: skip
    return 0
