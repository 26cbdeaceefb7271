"""`fleetsafe stop`, `fleetsafe release` and `fleetsafe stops`: the operator's console.

    fleetsafe stop --fleet --reason "person on the floor" --operator-key alice=alice.key
    fleetsafe stop --zone packing-station --land --reason drill --operator-key alice=alice.key \
        --config site/fleet.toml
    fleetsafe release --fleet --reason "floor clear" --operator-key alice=alice.key
    fleetsafe stops

Each signs its message with the operator's key (`--operator-key ID=PATH`; the shims and
supervisors must list that operator), publishes it, and then asks every holder (each shim and
supervisor answers `fleetsafe/stops/latched/<holder>`) what it now holds: `stop` exits 1 if no
holder confirms the stop within `--wait-s`, `release` exits 1 if a holder still holds a stop of
that scope. `stops` lists every signed stop and its holders, and then each supervisor that is
still holding drones at start-up until it has read back their shims' latched stops (from its
status: such a hold is no signed stop, yet those drones hover with a stop binding). A zone is
one of the policy's zones (`--config`'s policy, or `--policy`): its
polygon travels in the signed stop, so a shim needs no map.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from supervisor.arguments import UsageError, endpoint, identifier, input_file, number_in
from supervisor.arguments import principal_key as _principal_key
from supervisor.shim.keys import KeyFileError
from supervisor.shim.keys import load_key as _load_key
from supervisor.stops import envelope as env
from supervisor.stops.latch import DRONE, FLEET, HOLD, LAND, ZONE, Release, Scope, Stop

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    command = parser.prog.split()[-1]
    a = parser.add_argument
    if command in ("stop", "release"):
        scope = parser.add_mutually_exclusive_group(required=True)
        scope.add_argument("--fleet", action="store_true", help="every drone")
        scope.add_argument("--zone", type=identifier, help="a zone of the policy, by id")
        scope.add_argument("--drone", type=identifier, help="one drone, by id")
        a("--reason", required=True, help="why (recorded in every holder's log)")
        a("--operator-key", type=_principal_key, required=True, metavar="ID=PATH",
          help="the operator's id and key file")  # fmt: skip
    if command == "stop":
        a("--land", action="store_true", help="descend to the floor (default: hold in place)")
        a("--stop-id", type=identifier, help="the stop's id (default: <operator>-<time>)")
        a("--config", type=input_file, help="fleet config whose policy names the zones")
        a("--policy", help="policy id or TOML path naming the zones (instead of --config)")
    if command == "stops":
        a(
            "--operator-key",
            type=_principal_key,
            action="append",
            metavar="ID=PATH",
            help="verify each stop with this operator's key; repeatable (default: no check)",
        )
    a("--connect", type=endpoint, default=DEFAULT_CONNECT, help="zenoh endpoint to connect to")
    a("--zenoh-config", type=input_file, help="zenoh JSON5 file: TLS, user/password")
    a("--wait-s", type=number_in(0.1, 30.0), default=1.0, help="how long to ask the holders")


def load_key(path: str) -> bytes:
    """An operator's key file; its problems are ordinary mistakes (one line, exit 2)."""
    try:
        return _load_key(path)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None


def _zone(args: argparse.Namespace) -> Scope:
    """The policy's zone `--zone` (of `--policy`, or of `--config`'s policy), with its polygon."""
    from profiles import loading
    from supervisor.service.config import load_config

    policy_id = args.policy or load_config(args.config).policy
    policy = loading.load_policy(policy_id, loading.load_body_regions())
    zone = next((z for z in policy.zones if z.id == args.zone), None)
    if zone is None:
        known = ", ".join(z.id for z in policy.zones) or "none"
        raise UsageError(f"--zone {args.zone}: not a zone of policy {policy.id} ({known})")
    poly = tuple((float(x), float(y)) for x, y in zone.polygon_xy_m)
    lo, hi = (float(v) for v in zone.z_range_m)
    return Scope(ZONE, zone.id, poly, (lo, hi))


def _scope(args: argparse.Namespace, geometry: bool) -> Scope:
    """The scope flags; a stop's zone with its polygon from the policy, a release's by id."""
    if args.fleet:
        return Scope(FLEET)
    if args.drone:
        return Scope(DRONE, args.drone)
    if not geometry:
        return Scope(ZONE, args.zone)
    if args.config is None and args.policy is None:
        raise UsageError("--zone: give --config (its policy names the zones) or --policy")
    return _zone(args)


def _session(args: argparse.Namespace) -> Any:
    from supervisor.zenoh_session import client_config, open_session

    return open_session(client_config(args.connect, args.zenoh_config))


def _holders(session: Any, wait_s: float) -> dict[str, list[str]]:
    """holder -> the signed stops it holds (payloads), from every latched queryable."""
    out: dict[str, list[str]] = {}
    for reply in session.get(env.ALL_LATCHED, timeout=wait_s):
        if reply.ok is None:
            continue
        holder = str(reply.ok.key_expr).rsplit("/", 1)[-1]
        try:
            stops = json.loads(reply.ok.payload.to_bytes())
        except ValueError:
            continue
        out[holder] = [s for s in stops if isinstance(s, str)] if isinstance(stops, list) else []
    return out


def _readback_holds(session: Any, wait_s: float) -> list[str]:
    """One line per supervisor still holding drones at start-up until it reads back their
    shims' latched stops (its status's `stops.unread_shims`): those drones hover with a stop
    binding that no holder lists as a signed stop, so the console names it."""
    # here, not at the top: status_console imports this module, and the shim this package
    from supervisor.service.status_console import ask

    lines = []
    for sid, body in ask(session, "*", wait_s).items():
        stops = body.get("stops")
        if not isinstance(stops, dict):
            continue
        unread, left = stops.get("unread_shims"), stops.get("readback_left_s")
        if not isinstance(unread, list) or not unread:
            continue
        within = f", for at most {left:.0f} s more" if isinstance(left, int | float) else ""
        lines.append(
            f"  {sid} holds the drones of {', '.join(map(str, unread))} "
            f"until it has read back their latched stops (at start-up{within})"
        )
    return sorted(lines)


def _opened(payload: str, verifier: env.Verifier | None) -> Stop | str:
    """The stop in a held payload (verified when a key is given), or why it is not shown."""
    if verifier is not None:
        got = verifier.open_stop(payload.encode(), time.time_ns())
        return got if isinstance(got, Stop) else f"{got.reason} {got.detail}".strip()
    try:
        obj = json.loads(payload)
        return Stop(obj["stop_id"], env.parse_scope(obj["scope"]), obj["action"],
                    obj["reason"], obj["operator_id"], int(obj["stamp_ns"]))  # fmt: skip
    except (ValueError, KeyError, TypeError):
        return "malformed"


def run(args: argparse.Namespace) -> int:
    command = args._prog.split()[-1]
    if command == "stops":
        return _list(args)
    op_id, path = args.operator_key
    key = load_key(path)
    now = time.time_ns()
    seq = now  # strictly increasing per operator across invocations (the wall clock)
    if command == "stop":
        stop_id = args.stop_id or f"{op_id}-{now}"
        action = LAND if args.land else HOLD
        stop = Stop(stop_id, _scope(args, True), action, args.reason, op_id, now)
        payload = env.seal(env.stop_body(stop, seq), key, env.STOP_KEY)
        key_expr, what = env.STOP_KEY, f"stop {stop.label}"
    else:
        scope = _scope(args, False)
        release = Release(scope, args.reason, op_id, now)
        payload = env.seal(env.release_body(release, seq), key, env.RELEASE_KEY)
        key_expr, what = env.RELEASE_KEY, f"release of {scope.label}"
    with _session(args) as session:
        session.put(key_expr, payload)
        time.sleep(0.2)  # let the holders latch it before asking them
        holders = _holders(session, args.wait_s)
    print(f"fleetsafe {command}: sent {what}")
    if command == "stop":
        held = sorted(
            h for h, ps in holders.items()
            if any(isinstance(s := _opened(p, None), Stop) and s.stop_id == stop_id for p in ps)
        )  # fmt: skip
        print(f"  held by {len(held)} of {len(holders)} holders: {', '.join(held) or 'none'}")
        if not held:
            print(f"fleetsafe stop: no holder confirmed {stop_id} within {args.wait_s:g} s "
                  "(is the operator key trusted? are shims and supervisors reachable?)",
                  file=sys.stderr)  # fmt: skip
            return 1
        return 0
    still = sorted(
        h for h, ps in holders.items()
        for p in ps
        if isinstance(s := _opened(p, None), Stop) and s.scope.key == scope.key
        and s.stamp_ns <= now
    )  # fmt: skip
    if still:
        print(f"fleetsafe release: still held by {', '.join(sorted(set(still)))} (refused? "
              "is this operator allowed to release?)", file=sys.stderr)  # fmt: skip
        return 1
    print(f"  {len(holders)} holders answered; none holds a stop of {scope.label} any more")
    return 0


def _list(args: argparse.Namespace) -> int:
    verifier = None
    if args.operator_key:
        principals: dict[str, env.Principal] = {}
        for op_id, path in args.operator_key:
            prev = principals.get(op_id)
            principals[op_id] = env.Principal(
                op_id, (prev.keys if prev else ()) + (load_key(path),)
            )
        verifier = env.Verifier(principals)
    with _session(args) as session:
        holders = _holders(session, args.wait_s)
        readback = _readback_holds(session, args.wait_s)
    by_id: dict[str, tuple[Stop, list[str]]] = {}
    problems: list[str] = []
    for holder, payloads in sorted(holders.items()):
        for p in payloads:
            s = _opened(p, verifier)
            if isinstance(s, str):
                problems.append(f"{holder}: a stop that does not verify ({s})")
                continue
            by_id.setdefault(s.stop_id, (s, []))[1].append(holder)
    print(f"fleetsafe stops: {len(by_id)} active, from {len(holders)} holders"
          f"{'' if verifier else ' (unverified: give --operator-key to verify)'}")  # fmt: skip
    now = time.time_ns()
    for stop, who in sorted(by_id.values(), key=lambda x: x[0].stamp_ns):
        age_s = (now - stop.stamp_ns) / 1e9
        print(f"  {stop.stop_id}: {stop.action} {stop.scope.label}, by {stop.operator_id}, "
              f"{age_s:.0f} s ago: {stop.reason!r}; held by {', '.join(who)}")  # fmt: skip
    for line in readback:
        print(line)
    for line in problems:
        print(f"  ! {line}")
    return 0 if not problems else 1
