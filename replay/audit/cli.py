"""`fleetsafe audit LOG...`: terminal summary, JSON verdict, HTML report. Exit 0 on PASS or
WARN, 1 on FAIL, 3 on NO-EVIDENCE (nothing readable, or no decision)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from replay.audit.run import AuditOptions, audit_logs
from replay.audit.text import summary
from replay.audit.verdict import exit_code
from supervisor.arguments import Flatten, comma_list, input_file, number_in, output_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs",
        nargs="+",
        type=Path,  # replay.evidence refuses what is not a log, and says why
        metavar="LOG",
        help="MCAP files of one session, or directories of them (rotated files sort by name)",
    )
    parser.add_argument(
        "--json", type=output_file, help="write the JSON verdict here ('-': stdout)"
    )
    parser.add_argument(
        "--html", type=output_file, help="write the self-contained HTML report here"
    )
    parser.add_argument("--key-file", type=input_file, help="verify checkpoint HMACs with this key")
    parser.add_argument(
        "--trust",
        type=comma_list(str),
        nargs="+",
        action=Flatten,
        default=[],
        metavar="PUBKEY",
        help="verify Ed25519 checkpoint signatures against these public keys (.pub PEM files "
        "from `fleetsafe keys new`, or 64 hex digits), comma-separated; several for a key "
        "rotation",
    )
    parser.add_argument(
        "--response-time-s",
        type=number_in(0.0, 60.0, low_open=True),
        help="state compliance response time (default: latency + v_max/a_max)",
    )
    parser.add_argument(
        "--tolerance-mps",
        type=number_in(0.0, 10.0),
        default=0.05,
        help="state compliance speed tolerance",
    )
    parser.add_argument(
        "--processes",
        type=int,
        choices=(1, 2),
        default=2 if (os.cpu_count() or 1) > 1 else 1,
        help="2: a second (forked) process verifies the hash chain and re-decides the log's "
        "tail, the default with a core to spare; 1: all in this process. Same verdict either way",
    )
    parser.add_argument(
        "--chain-process", action="store_true", help="the same as --processes 2 (kept for scripts)"
    )
    parser.add_argument("--quiet", action="store_true", help="no terminal summary")
    parser.add_argument(
        "--progress",
        choices=("auto", "on", "off"),
        default="auto",
        help="how much of the logs is audited, on stderr about once a second (auto: when "
        "stderr is a terminal)",
    )


class Progress:
    """A line on stderr, rewritten at most once a second, and ended when the work is."""

    def __init__(
        self, stream: Any = sys.stderr, interval_s: float = 1.0, verb: str = "audited"
    ) -> None:
        self.stream, self.interval_s, self.verb = stream, interval_s, verb
        self.last_s = -math.inf
        self.shown = False

    def __call__(self, done_bytes: int, total_bytes: int) -> None:
        now = time.monotonic()
        if now - self.last_s < self.interval_s and done_bytes < total_bytes:
            return
        self.last_s = now
        pct = 100.0 * done_bytes / total_bytes if total_bytes else 100.0
        self.stream.write(
            f"\r  {self.verb} {done_bytes / 1e6:.0f} of {total_bytes / 1e6:.0f} MB ({pct:.0f} %)"
        )
        self.stream.flush()
        self.shown = True

    def end(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


_Progress = Progress  # the name tests and scripts used


def _clean(x: Any) -> Any:
    """JSON has no inf/NaN: write them as strings."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def read_public_key(spec: str) -> bytes:
    """A raw 32-byte Ed25519 public key from a PEM file or 64 hex digits. Raises ValueError."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

    path = Path(spec)
    if path.is_file():
        try:
            key = serialization.load_pem_public_key(path.read_bytes())
        except ValueError as exc:
            raise ValueError(f"{spec}: not a PEM public key: {exc}") from exc
        if not isinstance(key, Ed25519PublicKey):
            raise ValueError(f"{spec}: a {type(key).__name__}, not an Ed25519 public key")
        return key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    try:
        raw = bytes.fromhex(spec)
    except ValueError:
        raw = b""
    if len(raw) != 32:
        raise ValueError(f"{spec}: neither a public key file nor 64 hex digits")
    return raw


def run(args: argparse.Namespace) -> int:
    key = None
    if args.key_file is not None:
        from supervisor.recording.config import read_key_file

        key = read_key_file(args.key_file)
    try:
        trusted = tuple(read_public_key(k) for k in args.trust)
    except ValueError as exc:
        print(f"fleetsafe audit: --trust: {exc}", file=sys.stderr)
        return 2
    two = args.processes == 2 or args.chain_process
    show = args.progress == "on" or (args.progress == "auto" and sys.stderr.isatty())
    progress = Progress() if show else None
    opts = AuditOptions(
        key, args.response_time_s, args.tolerance_mps, two, progress, trusted=trusted
    )
    try:
        result = audit_logs(sorted(args.logs), opts)
    finally:
        if progress is not None:
            progress.end()
    rep = _clean(result.report)
    if not args.quiet:
        print(summary(result.report))
        print(f"  audited in {result.processes} process{'es' if result.processes > 1 else ''}")
    if args.json is not None:
        text = json.dumps(rep, indent=2)
        if str(args.json) == "-":
            sys.stdout.write(text + "\n")
        else:
            args.json.write_text(text)
    if args.html is not None:
        from replay.audit.html import render

        args.html.write_text(render(result))
        if not args.quiet:
            print(f"  report: {args.html}")
    return exit_code(result.verdict)
