"""`fleetsafe shard`: the supervisor service as one shard of a fleet.

    fleetsafe shard --config fleet.toml --supervisor-id sup-2 \
        --connect tls/router:7447 --tls-ca ca.pem --user supervisor-sup-2 --password-file pw

Every shard loads the same fleet config and is given its own `--supervisor-id`. It joins the
router as a client with a short lease, announces its liveliness token, watches the others'
(`ShardMembership`) and serves only the drones rendezvous hashing gives it (`ShardedTransport`).
With `--record DIR` it records to `DIR/<supervisor-id>/`: one log per shard.

Stdout carries one JSON line per event (`ready`, `change`, `stopped`) with the wall-clock stamp,
the members and the drones gained and lost, for operators and the fault-injection tests.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from typing import Any

import zenoh

from profiles.loading import ProfileError
from supervisor.arguments import endpoint, input_file, number_in, output_dir
from supervisor.core.clock import SystemClock
from supervisor.deploy import zenoh_documents as docs
from supervisor.deploy.masked_outputs import MaskedOutputs
from supervisor.deploy.membership import Change, ShardMembership
from supervisor.deploy.shard_subscriptions import ShardSubscriptions
from supervisor.deploy.sharded_transport import ShardedTransport, drone_resolver
from supervisor.service import setup
from supervisor.service.config import ConfigError, FleetConfig, load_config
from supervisor.service.main import open_sink
from supervisor.service.signals import stop_event_on_signals
from supervisor.service.supervisor import Supervisor
from supervisor.service.zenoh_transport import ZenohTransport
from supervisor.zenoh_session import open_session

# samples each per-drone input key's ring holds between two of the loop's polls: only the newest
# is used; polling an empty one costs ~0.12 µs (300 in 36 µs, per idle look every 0.5 ms)
DRONE_RING = 4


class SessionTransport(ZenohTransport):
    """The service's zenoh transport over a session opened with a deployment document."""

    def __init__(self, session: zenoh.Session) -> None:
        super().__init__(session=session)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", type=input_file, help="fleet config TOML (default: the embedded one)"
    )
    parser.add_argument(
        "--supervisor-id", required=True, help="this shard's id (each shard its own; required)"
    )
    parser.add_argument(
        "--connect",
        action="append",
        required=True,
        type=endpoint,
        metavar="ENDPOINT",
        help="the router to join, e.g. tls/router:7447; repeatable (required)",
    )
    parser.add_argument(
        "--record", type=output_dir, metavar="DIR", help="log to DIR/<supervisor-id>"
    )
    parser.add_argument(
        "--replicas",
        type=number_in(1, 16, integer=True),
        default=1,
        help="supervisors per drone",
    )
    parser.add_argument(
        "--handoff-s",
        type=number_in(0.0, 60.0),
        default=0.1,
        help="a joining shard takes over its drones after this long",
    )
    parser.add_argument(
        "--subscribe",
        choices=["per-drone", "wildcard"],
        default="per-drone",
        help="per-drone: the router sends this shard only its drones' inputs",
    )
    parser.add_argument(
        "--lease-ms",
        type=number_in(100, 600_000, integer=True),
        default=docs.DEFAULT_LEASE_MS,
        help="zenoh lease: a silent shard is dropped after this long",
    )
    parser.add_argument(
        "--keep-alive",
        type=number_in(1, 100, integer=True),
        default=docs.DEFAULT_KEEP_ALIVE,
        help="keep-alive messages per lease",
    )
    parser.add_argument("--user", help="zenoh user name (usrpwd), e.g. supervisor-sup-2")
    parser.add_argument(
        "--password-file",
        type=input_file,
        help="this user's password (the file's text, trailing newline ignored)",
    )
    parser.add_argument("--tls-ca", type=input_file, help="CA certificate (PEM) for the router")
    parser.add_argument("--tls-cert", type=input_file, help="client certificate (PEM, mutual TLS)")
    parser.add_argument("--tls-key", type=input_file, help="its private key (PEM)")


def shard_config(args: argparse.Namespace) -> FleetConfig:
    config = load_config(args.config)
    rmw = [d.id for d in config.drones if d.codec == "rmw_zenoh"]
    if rmw:  # their keys are not filtered per shard yet: every shard would answer them
        raise ValueError(f"drones {rmw[:5]}: codec 'rmw_zenoh' is not supported by shards yet")
    update: dict[str, object] = {
        "supervisor_id": args.supervisor_id,
        "zenoh": config.zenoh.model_copy(
            update={"mode": "client", "listen": (), "connect": tuple(args.connect)}
        ),
    }
    if args.record is not None:
        update["recording"] = config.recording.model_copy(
            update={"directory": args.record / args.supervisor_id}
        )
    return config.model_copy(update=update)


def session_document(args: argparse.Namespace) -> dict[str, Any]:
    tls = None
    if args.tls_ca is not None:
        mutual = args.tls_cert is not None
        tls = docs.TlsFiles(args.tls_ca, args.tls_cert, args.tls_key, mutual=mutual)
    auth = None
    if args.user is not None:
        password = args.password_file.read_text("utf-8").strip() if args.password_file else ""
        auth = docs.UserPassword(args.user, password)
    return docs.client_document(
        args.connect, tls=tls, auth=auth, lease_ms=args.lease_ms, keep_alive=args.keep_alive
    )


_emit_lock = threading.Lock()


def _emit(event: str, **fields: object) -> None:
    """One JSON line on stdout (the liveliness callback and the main thread both emit)."""
    line = json.dumps({"event": event, "t_ns": time.time_ns(), **fields})
    with _emit_lock:
        print(line, flush=True)


def run(args: argparse.Namespace) -> int:
    try:
        config = shard_config(args)
        loaded = setup.load_model(config)
        doc = session_document(args)
    except (ConfigError, ProfileError, ValueError, OSError) as exc:
        print(f"fleetsafe shard: {exc}", file=sys.stderr)
        return 2
    stop = stop_event_on_signals()
    clock = SystemClock()

    subs: list[ShardSubscriptions] = []

    def on_change(change: Change) -> None:
        for sub in subs:
            sub.changed()
        _emit("change", members=change.members, gained=change.gained, lost=change.lost)

    drones = [d.id for d in config.drones]
    membership = ShardMembership(
        config.supervisor_id,
        drones,
        clock,
        replicas=args.replicas,
        handoff_s=args.handoff_s,
        on_change=on_change,
    )
    ros = [(d.id, d.ros_namespace) for d in config.drones if d.ros_namespace]
    try:
        transport = SessionTransport(open_session(docs.to_config(doc)))
    except zenoh.ZError as exc:  # unreachable router, refused credentials or certificate
        print(f"fleetsafe shard: {exc}", file=sys.stderr)
        return 2
    if args.subscribe == "per-drone":
        # per-drone rings drained by the decision loop (shard_subscriptions.py: with direct
        # callbacks a busy shard's inputs queued behind the interpreter until all were stale)
        subs.append(ShardSubscriptions(transport.session, membership, clock, ring=DRONE_RING))
    sharded = ShardedTransport(
        transport, membership, clock, drone_resolver(ros), subs[0] if subs else None
    )
    try:
        membership.attach(transport.session)
        sink = open_sink(config, loaded) if args.record is not None else None
        sup = Supervisor(config, sharded, clock=clock, sink=sink, loaded=loaded)
        sup.outputs = MaskedOutputs(sup.outputs, membership)  # type: ignore[assignment]
        sup.start()
        setup.freeze_startup_heap()
        for sub in subs:
            sub.start()
        _emit(
            "ready",
            supervisor_id=config.supervisor_id,
            members=membership.members(),
            served=sorted(membership.owned_ids()),
        )
        while not stop.wait(0.2):
            pass
        sup.stop()
        _emit(
            "stopped",
            supervisor_id=config.supervisor_id,
            dropped_inputs=sharded.dropped_inputs,
            dropped_outputs=sharded.dropped_outputs,
        )
    finally:
        membership.close()
        for sub in subs:
            sub.close()
        transport.close()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m supervisor.deploy.shard")
    add_arguments(parser)
    return run(parser.parse_args())


if __name__ == "__main__":
    raise SystemExit(main())
