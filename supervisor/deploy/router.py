"""`fleetsafe router`: a zenoh router in this process (no zenohd binary needed).

Supervisors, drones and detectors connect to it as clients. It listens on `tcp/` and `tls/`
endpoints; TLS uses a private CA (`--tls-ca`) and the router's certificate and key, optionally
requiring client certificates (`--mtls`, whose common names the ACL can name); user/password
authentication reads a `user:password` dictionary (`--usrpwd-dictionary`); `--acl` takes the
document written by `fleetsafe acl`. `--write-config FILE` writes the same configuration as a
JSON5 file and exits: `zenohd -c FILE` then runs a stock router identically.

Exit status: 0 after SIGINT, SIGTERM or `--duration-s`; 2 on a configuration error.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import Any

import zenoh

from supervisor.arguments import endpoint, input_file, number_in, output_file
from supervisor.deploy import zenoh_documents as docs
from supervisor.service.signals import wait_for_stop
from supervisor.zenoh_session import open_session

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--listen",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help=f"endpoint to listen on; repeatable (default: {DEFAULT_LISTEN})",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        type=endpoint,
        help="another router to mesh with; repeatable",
    )
    parser.add_argument("--config", type=input_file, help="a zenoh JSON5 config to start from")
    parser.add_argument("--acl", type=input_file, help="access control written by `fleetsafe acl`")
    parser.add_argument("--tls-ca", type=input_file, help="CA certificate (PEM) verifying peers")
    parser.add_argument("--tls-cert", type=input_file, help="the router's certificate (PEM)")
    parser.add_argument("--tls-key", type=input_file, help="the router's private key (PEM)")
    parser.add_argument("--mtls", action="store_true", help="require client certificates")
    parser.add_argument(
        "--usrpwd-dictionary",
        type=input_file,
        metavar="FILE",
        help="accepted `user:password` lines: clients must authenticate",
    )
    parser.add_argument("--user", help="the router's own user (for router-to-router links)")
    parser.add_argument(
        "--password-file",
        type=input_file,
        help="the router's own password (trailing newline ignored)",
    )
    parser.add_argument(
        "--lease-ms",
        type=number_in(100, 600_000, integer=True),
        default=docs.DEFAULT_LEASE_MS,
        help="zenoh lease: a silent client is dropped after this long",
    )
    parser.add_argument(
        "--keep-alive",
        type=number_in(1, 100, integer=True),
        default=docs.DEFAULT_KEEP_ALIVE,
        help="keep-alive messages per lease",
    )
    parser.add_argument(
        "--write-config",
        type=output_file,
        metavar="FILE",
        help="write the JSON5 config (for zenohd -c) and exit",
    )
    parser.add_argument(
        "--duration-s",
        type=number_in(0.0, low_open=True),
        help="stop after this long (tests; default: until SIGINT/SIGTERM)",
    )


def load_access_control(path: Path) -> dict[str, Any]:
    """The `access_control` block of a JSON5 file (parsed by zenoh itself)."""
    try:
        conf = zenoh.Config.from_file(str(path))
        block = json.loads(conf.get_json("access_control"))
    except (zenoh.ZError, ValueError) as exc:
        raise ValueError(f"{path}: not a zenoh JSON5 config with access_control: {exc}") from None
    if not isinstance(block, dict) or not block.get("enabled"):
        raise ValueError(f"{path}: access_control is missing or not enabled")
    return block


def document(args: argparse.Namespace) -> dict[str, Any]:
    tls = None
    if args.tls_ca or args.tls_cert or args.tls_key or args.mtls:
        if args.tls_ca is None:
            raise ValueError("TLS: --tls-ca is required with --tls-cert/--tls-key/--mtls")
        tls = docs.TlsFiles(args.tls_ca, args.tls_cert, args.tls_key, mutual=args.mtls)
    auth = None
    if args.usrpwd_dictionary or args.user:
        password = None
        if args.password_file is not None:
            password = args.password_file.read_text("utf-8").strip()
        auth = docs.UserPassword(args.user, password, args.usrpwd_dictionary)
    return docs.router_document(
        args.listen or [DEFAULT_LISTEN],
        connect=args.connect,
        tls=tls,
        auth=auth,
        access_control=load_access_control(args.acl) if args.acl else None,
        lease_ms=args.lease_ms,
        keep_alive=args.keep_alive,
    )


def warnings(doc: dict[str, Any]) -> list[str]:
    """Configurations that would deny every client: ACL identities nothing can present."""
    acl = doc.get("access_control") or {}
    subjects = acl.get("subjects") or []
    tls = doc["transport"]["link"].get("tls") or {}
    usrpwd = doc["transport"].get("auth", {}).get("usrpwd", {})
    out = []
    # zenoh's parser gives every subject every member, null when the file omits it: test the
    # values, not the keys
    if any(s.get("usernames") for s in subjects) and not usrpwd.get("dictionary_file"):
        out.append(
            "the ACL names users but there is no --usrpwd-dictionary: no client has a user "
            "name, so every subject that names users is denied"
        )
    if any(s.get("cert_common_names") for s in subjects) and not tls.get("enable_mtls"):
        out.append(
            "the ACL names certificates but --mtls is off: no client presents one, so every "
            "subject that names certificates is denied"
        )
    return out


def describe(doc: dict[str, Any]) -> str:
    tls = doc["transport"]["link"].get("tls")
    usrpwd = doc["transport"].get("auth", {}).get("usrpwd", {})
    acl = doc.get("access_control")
    return ", ".join(
        [
            "listen " + " ".join(doc["listen"]["endpoints"]),
            "mTLS" if tls and tls["enable_mtls"] else "TLS" if tls else "no TLS",
            "usrpwd" if usrpwd.get("dictionary_file") else "no usrpwd",
            f"ACL {len(acl['policies'])} policies" if acl else "no ACL",
            f"lease {doc['transport']['link']['tx']['lease']} ms",
        ]
    )


def run(args: argparse.Namespace) -> int:
    try:
        doc = document(args)
        base = zenoh.Config.from_file(str(args.config)) if args.config else None
        conf = docs.to_config(doc, base)
    except (ValueError, OSError, zenoh.ZError) as exc:
        print(f"fleetsafe router: {exc}", file=sys.stderr)
        return 2
    for warning in warnings(doc):
        print(f"fleetsafe router: warning: {warning}", file=sys.stderr)
    if args.write_config is not None:
        full = json.loads(str(conf)) if base is not None else doc
        text = docs.dumps(full, "written by `fleetsafe router`; run with: zenohd -c <this file>")
        args.write_config.write_text(text, "utf-8")
        print(f"fleetsafe router: wrote {args.write_config}")
        return 0
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1`: every thread's stack, to stderr
    try:
        session = open_session(conf)
    except zenoh.ZError as exc:
        print(f"fleetsafe router: {exc}", file=sys.stderr)
        return 2
    try:
        print(f"fleetsafe router: ready zid {session.info.zid()} ({describe(doc)})", flush=True)
        wait_for_stop(stop, args.duration_s)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        try:
            session.close()
            print("fleetsafe router: stopped", flush=True)
        except zenoh.ZError as exc:
            # zenoh gives up closing a link after its own timeout (~10 s, e.g. on a loaded host
            # or a lossy link): a router keeps no state, so the stop is still a clean one
            print(f"fleetsafe router: stopped ({exc})", flush=True)
    return 0
