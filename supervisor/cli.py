"""`fleetsafe` command line: a thin dispatcher.

Each subcommand lives in its own module exposing `add_arguments(parser)` and `run(args) -> int`;
modules are imported lazily so that, for example, `fleetsafe shim` needs only zenoh.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("supervisor.service.main", "run the supervisor on a fleet config (embedded defaults)"),
    "demo": ("supervisor.demo.main", "the paper's validation scenario, simulated over zenoh"),
    "caps": ("profiles.card", "print a safety card: force- and separation-limited speeds"),
    "profiles": ("profiles.listing", "list the shipped airframe profiles and policies"),
    "profile": ("profiles.trials.cli", "build a profile from impact trials, or synthesize trials"),
    "audit": ("replay.audit.cli", "certification audit of MCAP compliance logs"),
    "fleet-audit": ("supervisor.deploy.fleet_audit", "audit several shards' logs as one fleet"),
    "replay": ("replay.rerun_core", "re-run a log's inputs through the core and diff decisions"),
    "play": ("replay.play", "republish a log's inputs onto zenoh"),
    "view": ("replay.view", "write or serve a rerun recording of a log"),
    "keys": ("supervisor.recording.signing", "make an Ed25519 key pair for signing logs"),
    "shim": ("supervisor.shim.cli", "the drone-side watchdog and command authenticator"),
    "shard": ("supervisor.deploy.shard", "run the supervisor as one shard of a fleet"),
    "router": ("supervisor.deploy.router", "run a zenoh router in-process"),
    "acl": ("supervisor.deploy.acl", "generate zenoh access control from a fleet config"),
    "bench": ("supervisor.benchmarks", "benchmarks that print figures (core, e2e, ...)"),
}


def build_parser(argv: Sequence[str]) -> tuple[argparse.ArgumentParser, object | None]:
    parser = argparse.ArgumentParser(prog="fleetsafe", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    module = None
    for name, (mod_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(mod_name)
            module.add_arguments(p)
    return parser, module


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser, module = build_parser(args_list)
    args = parser.parse_args(args_list)
    if module is None:
        parser.print_help()
        return 2
    return int(module.run(args) or 0)  # type: ignore[attr-defined]


if __name__ == "__main__":
    raise SystemExit(main())
