"""fleetsafe: a safety supervisor for fleets of indoor drones that fly near people.

It caps every drone's commanded speed, centrally and over zenoh, so that a contact with a person
stays within the body region's force limit (bench impact tests turned into runtime limits), and
writes MCAP compliance logs that an auditor can certify from.

Each subcommand lives in its own module exposing `add_arguments(parser)` and `run(args) -> int`;
modules are imported lazily so that, for example, `fleetsafe shim` needs only zenoh.

Errors: an ordinary mistake (a missing file, an unknown id, a number out of range, a config
field) prints one line, `fleetsafe <command>: <what>: <why>`, and exits 2. `--debug` adds the
traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from supervisor.arguments import UsageError

USAGE_EXIT = 2

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "init": ("supervisor.starter", "write a commented starter fleet.toml (and shim/ACL files)"),
    "run": ("supervisor.service.main", "run the supervisor on a fleet config (embedded defaults)"),
    "demo": ("supervisor.demo.main", "the paper's validation scenario, simulated over zenoh"),
    "caps": ("profiles.caps_command", "print a safety card: force- and separation-limited speeds"),
    "profiles": ("profiles.listing", "list the shipped airframe profiles and policies"),
    "profile": ("profiles.trials.cli", "build a profile from impact trials, or synthesize trials"),
    "audit": ("replay.audit.cli", "certification audit of MCAP compliance logs"),
    "fleet-audit": ("supervisor.deploy.fleet_audit", "audit several shards' logs as one fleet"),
    "replay": ("replay.rerun_core", "re-run a log's inputs through the core and diff decisions"),
    "test": ("replay.scenarios.cli", "run scenario files (*.scenario.toml) and judge them"),
    "play": ("replay.play", "republish a log's inputs onto zenoh"),
    "view": ("replay.view", "write or serve a rerun recording of a log"),
    "keys": ("supervisor.recording.signing", "make an Ed25519 key pair for signing logs"),
    "shim": ("supervisor.shim.cli", "the drone-side watchdog and command authenticator"),
    "shard": ("supervisor.deploy.shard", "run the supervisor as one shard of a fleet"),
    "router": ("supervisor.deploy.router", "run a zenoh router in-process"),
    "acl": ("supervisor.deploy.acl", "generate zenoh access control from a fleet config"),
    "stop": ("supervisor.stops.console", "stop the fleet, a zone or a drone (latched, signed)"),
    "release": ("supervisor.stops.console", "release the stops of exactly one scope (signed)"),
    "stops": ("supervisor.stops.console", "list the active stops every holder reports"),
    "status": ("supervisor.service.status_console", "how running supervisors serve, CPU cost"),
    "estop": ("supervisor.stops.interlock", "a facility interlock: input to signed stops"),
    "bench": ("supervisor.benchmarks", "benchmarks that print figures (core, e2e, ...)"),
}


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Shows every option's default, unless its help already says it or there is none."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == []
            or default is argparse.SUPPRESS
            or action.option_strings == []
        ):
            return text
        shown = ",".join(map(str, default)) if isinstance(default, list | tuple) else default
        return f"{text} (default: {str(shown).replace('%', '%%')})"


class Parser(argparse.ArgumentParser):
    """A parser whose errors are one line, `<prog>: <message>`, exit status 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        parsed, rest = super().parse_known_args(args, namespace)
        if not hasattr(parsed, "_prog"):  # the innermost subcommand finishes first
            parsed._prog = self.prog
        return parsed, rest

    def parse_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:  # named by the subcommand that did not know them, not by "fleetsafe"
            prog = getattr(parsed, "_prog", self.prog)
            self.exit(
                USAGE_EXIT,
                f"{prog}: unrecognized arguments: {' '.join(extras)} (see {prog} --help)\n",
            )
        return parsed

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_EXIT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _version() -> str:
    from importlib import metadata  # ~30 ms to import: only for --version

    try:
        return metadata.version("fleetsafe")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """`--version`, looked up only when asked for (importlib.metadata costs ~30 ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str, help: str | None = None) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> NoReturn:
        sys.stdout.write(f"fleetsafe {_version()}\n")
        parser.exit(0)


def build_parser(argv: Sequence[str]) -> tuple[argparse.ArgumentParser, object | None]:
    head, _, _ = (__doc__ or "").partition("\n\nEach subcommand")
    parser = Parser(prog="fleetsafe", description=head)
    parser.add_argument("--version", action=_VersionAction, help="show the version and exit")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error, not just its line"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    module = None
    for name, (mod_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(mod_name)
            if name == "bench":  # it too imports only what is named: the benchmark
                module.add_arguments(p, argv)
            else:
                module.add_arguments(p)
    return parser, module


def ordinary_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean the user gave something wrong, not that fleetsafe has a bug."""
    kinds: list[type[BaseException]] = [UsageError, argparse.ArgumentTypeError, OSError]
    for mod_name, attr in (
        ("supervisor.service.config", "ConfigError"),
        ("profiles.loading", "ProfileError"),
        ("replay.scenarios.loading", "ScenarioError"),
        ("zenoh", "ZError"),
    ):
        module = sys.modules.get(mod_name)  # only what the command imported can have raised
        kind = getattr(module, attr, None) if module is not None else None
        if isinstance(kind, type) and issubclass(kind, BaseException):
            kinds.append(kind)
    return tuple(kinds)


ZENOH_SOURCE = re.compile(r"\s+at /\S+\.rs:\d+\.?$")  # where in zenoh's Rust it was raised


def describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    text = str(exc) or type(exc).__name__
    if type(exc).__module__.startswith("zenoh"):
        return "zenoh: " + ZENOH_SOURCE.sub("", text.strip())
    return text


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser, module = build_parser(args_list)
    try:
        args = parser.parse_args(args_list)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else USAGE_EXIT
    if module is None:
        parser.print_help()
        return USAGE_EXIT
    try:
        return int(module.run(args) or 0)  # type: ignore[attr-defined]
    except KeyboardInterrupt:
        return 130
    except Exception as exc:
        if not isinstance(exc, ordinary_errors()):
            raise  # a bug: the traceback is the report
        if args.debug:
            traceback.print_exc()
        print(f"{getattr(args, '_prog', 'fleetsafe')}: {describe(exc)}", file=sys.stderr)
        return USAGE_EXIT


if __name__ == "__main__":
    raise SystemExit(main())
