"""Argument types for the `fleetsafe` CLI: ordinary mistakes caught when the command line is
parsed, before any long work starts, each with a one-line reason naming the culprit.

Every type raises `argparse.ArgumentTypeError`, which the CLI's parser turns into
`fleetsafe <command>: argument <option>: <what>: <why>` and exit status 2. Errors found later
(a config file's field, a profile id) are raised as `UsageError` or the loaders' own errors and
reach the same one line through `supervisor.cli.main`.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"


class UsageError(Exception):
    """An ordinary mistake found after parsing: printed as one line, exit status 2."""


def _fail(path: Path | str, why: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"{path}: {why}")


def input_file(text: str) -> Path:
    """A readable regular file."""
    path = Path(text)
    if not path.exists():
        raise _fail(path, "no such file")
    if path.is_dir():
        raise _fail(path, "is a directory, not a file")
    try:
        with path.open("rb"):
            pass
    except OSError as exc:
        raise _fail(path, f"cannot read: {exc.strerror or exc}") from None
    return path


def mcap_file(text: str) -> Path:
    """A readable file that starts as an MCAP file does (a truncated log still does)."""
    path = input_file(text)
    with path.open("rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        why = "empty file" if not head else f"does not start with the MCAP magic (got {head!r})"
        raise _fail(path, f"not an MCAP log: {why}")
    return path


def mcap_file_or_dir(text: str) -> Path:
    """An MCAP file, or a directory holding at least one `*.mcap` (searched recursively)."""
    path = Path(text)
    if path.is_dir():
        if not any(path.rglob("*.mcap")):
            raise _fail(path, "no *.mcap file in this directory (or below it)")
        return path
    return mcap_file(text)


def _probe_directory(directory: Path) -> None:
    """Create and remove a temporary file: the only honest writability test (root passes
    `os.access` everywhere, a read-only mount fails only on write)."""
    try:
        fd, name = tempfile.mkstemp(dir=directory, prefix=".fleetsafe-probe-")
    except OSError as exc:
        raise _fail(directory, f"cannot write here: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(name)


def output_file(text: str) -> Path:
    """A file that can be written: its folder exists and is writable, and it is not a folder.
    `-` (stdout) passes through."""
    path = Path(text)
    if text == "-":
        return path
    if path.is_dir():
        raise _fail(path, "is a directory; give a file name")
    parent = path.parent
    if not parent.exists():
        raise _fail(path, f"folder {parent} does not exist")
    if not parent.is_dir():
        raise _fail(path, f"{parent} is not a folder")
    if path.exists():
        try:
            with path.open("ab"):
                pass
        except OSError as exc:
            raise _fail(path, f"cannot write: {exc.strerror or exc}") from None
    else:
        _probe_directory(parent)
    return path


def output_dir(text: str) -> Path:
    """A directory to write into: created (with its parents) when missing, then probed."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise _fail(path, "exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(path, f"cannot create the directory: {exc.strerror or exc}") from None
    _probe_directory(path)
    return path


def _number(kind: Callable[[str], float], text: str) -> float:
    try:
        value = kind(text)
    except ValueError:
        name = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r}: not {name}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be finite")
    return value


def number_in(
    low: float | None = None,
    high: float | None = None,
    *,
    integer: bool = False,
    low_open: bool = False,
) -> Callable[[str], float]:
    """A finite number in [low, high] (or (low, high] with `low_open`); the message gives the
    allowed range."""
    kind: Callable[[str], float] = int if integer else float
    if low is None:
        allowed = f"at most {high:g}"
    elif high is None:
        allowed = f"{'greater than' if low_open else 'at least'} {low:g}"
    else:
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}]"

    def parse(text: str) -> float:
        value = _number(kind, text)
        below = low is not None and (value <= low if low_open else value < low)
        if below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text}: must be {allowed}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in errors
    return parse


class Flatten(argparse.Action):
    """With `type=comma_list(...)` and `nargs="+"`: `1,10 100` -> [1, 10, 100], so that the old
    spelling (space-separated) keeps working beside the one documented (comma-separated)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        items = list(getattr(namespace, self.dest, None) or [])
        for value in values if isinstance(values, list) else [values]:
            items.extend(value if isinstance(value, list) else [value])
        setattr(namespace, self.dest, items)


def add_rate_arguments(parser: argparse.ArgumentParser) -> None:
    """`--rate` and `--pose-rate` of the benches that drive a load generator: per drone per
    second, refused outside (0, 10,000]."""
    rate = number_in(0.0, 10_000.0, low_open=True)
    parser.add_argument("--rate", type=rate, default=50.0, help="commands per drone per second")
    parser.add_argument("--pose-rate", type=rate, default=10.0, help="poses per drone per second")


def comma_list(item: Callable[[str], object]) -> Callable[[str], list[object]]:
    """`1,10,100` -> [1, 10, 100]; each item parsed (and checked) by `item`. Declare the option
    with `nargs="+", action=Flatten` so the old spelling `1 10 100` still works."""

    def parse(text: str) -> list[object]:
        parts = [p.strip() for p in text.split(",") if p.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"{text!r}: an empty list")
        return [item(p) for p in parts]

    parse.__name__ = "list"
    return parse


def require_extra(module: str, extra: str, what: str) -> None:
    """Raise UsageError naming the install command when an optional dependency is missing."""
    if importlib.util.find_spec(module) is None:
        raise UsageError(
            f"{what} needs the optional package {module}: pip install -e '.[{extra}]' "
            f"(or pip install 'fleetsafe[{extra}]')"
        )


IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")


def endpoint_problem(text: str) -> str | None:
    """Why `text` is not a zenoh endpoint `<protocol>/<address>[?metadata][#config]`, or None.
    Checked here so that the error names the option or field, not zenoh's internals."""
    protocol, sep, rest = text.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    if not sep or not address:
        return "not a zenoh endpoint: expected <protocol>/<address>, e.g. tcp/127.0.0.1:7447"
    if protocol not in IP_PROTOCOLS + OTHER_PROTOCOLS:
        known = ", ".join(IP_PROTOCOLS + OTHER_PROTOCOLS)
        return f"unknown protocol {protocol!r} (known: {known})"
    if protocol in IP_PROTOCOLS:
        host, colon, port = address.rpartition(":")
        if not colon or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
            example = f"{protocol}/127.0.0.1:7447"
            return f"{protocol} needs <host>:<port> with a port in [0, 65535], e.g. {example}"
    return None


def endpoint(text: str) -> str:
    problem = endpoint_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(f"{text!r}: {problem}")
    return text


_ID_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


def identifier(text: str) -> str:
    """An id usable as one zenoh key chunk (drone, zone, operator): [A-Za-z0-9_.-]{1,64}."""
    if not 1 <= len(text) <= 64 or not set(text) <= _ID_CHARS:
        raise argparse.ArgumentTypeError(f"{text!r}: an id is 1-64 of A-Z a-z 0-9 _ - .")
    return text


def principal_key(text: str) -> tuple[str, str]:
    """`ID=PATH`: a principal's id and its readable key file."""
    op_id, sep, path = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ID=PATH (for example alice=op.key)")
    return identifier(op_id), str(input_file(path))
