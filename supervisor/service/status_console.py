"""`fleetsafe status`: ask running supervisors how they are doing, and what serving costs.

    fleetsafe status                       # every supervisor reachable at the default endpoint
    fleetsafe status --every 5             # and again every 5 s: rates over each 5 s
    fleetsafe status --supervisor-id sup-1 --connect tls/router:7447 --zenoh-config client.json5

It queries `fleetsafe/supervisor/<id>/status` (every supervisor and shard with `*`, the default)
as a zenoh client. For each one it prints:
- what it serves: drones, commands served a second, the decision loop's busy fraction;
- what that costs: CPU µs per served command (supervisor and writer processes) and the cores in
  use (`status_rates`);
- who hovers now and why, the records its recorder dropped and the inputs it refused.

The first read shows averages since each supervisor started. With `--every S`, each later read
shows rates over the last S seconds. Exit status 1 when no supervisor answers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Any

from supervisor.arguments import UsageError, endpoint, identifier, input_file, number_in
from supervisor.service import status_rates
from supervisor.stops.console import DEFAULT_CONNECT
from supervisor.wire import keys
from supervisor.zenoh_session import client_config, open_session


def _supervisor(text: str) -> str:
    return text if text == "*" else identifier(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    a = parser.add_argument
    a("--supervisor-id", type=_supervisor, default="*", help="one supervisor, or * for every one")
    a("--connect", type=endpoint, default=DEFAULT_CONNECT, help="zenoh endpoint to connect to")
    a("--zenoh-config", type=input_file, help="zenoh JSON5 file: TLS, user/password")
    a("--wait-s", type=number_in(0.1, 30.0), default=1.0, help="how long to wait for replies")
    a("--every", type=number_in(0.5, 3600.0), metavar="S", help="read again every S seconds")
    a("--count", type=number_in(1, 1_000_000, integer=True), help="reads in all (with --every)")
    a("--json", action="store_true", help="one JSON object per supervisor and read, no prose")


def ask(session: Any, supervisor_id: str, wait_s: float) -> dict[str, dict[str, Any]]:
    """supervisor id -> its status reply, for every supervisor that answered in `wait_s`."""
    out: dict[str, dict[str, Any]] = {}
    for reply in session.get(keys.status(supervisor_id), timeout=wait_s):
        if reply.ok is None:
            continue
        try:
            body = json.loads(reply.ok.payload.to_bytes())
        except ValueError:
            continue
        if isinstance(body, dict):
            out[str(body.get("supervisor_id", reply.ok.key_expr))] = body
    return out


def _print(load: status_rates.Load, as_json: bool) -> None:
    if not as_json:
        print(status_rates.describe(load), flush=True)
        return
    row = {**dataclasses.asdict(load), "us_per_cmd": load.us_per_cmd}
    nan = [k for k, v in row.items() if isinstance(v, float) and math.isnan(v)]
    print(json.dumps({**row, **dict.fromkeys(nan)}), flush=True)  # NaN (nothing served): null


def run(args: argparse.Namespace) -> int:
    if args.count is not None and args.every is None:
        raise UsageError("--count: give --every too (the time between reads)")
    reads = 1 if args.every is None else args.count  # None: until interrupted
    session = open_session(client_config(args.connect, args.zenoh_config))
    try:
        last: dict[str, dict[str, Any]] = {}
        n = 0
        while reads is None or n < reads:
            if n:
                time.sleep(args.every)
            got = ask(session, args.supervisor_id, args.wait_s)
            if not got:
                print(f"fleetsafe status: no supervisor answered on {args.connect} within "
                      f"{args.wait_s:g} s", file=sys.stderr)  # fmt: skip
                return 1
            for sid in sorted(got):
                _print(status_rates.load(got[sid], last.get(sid)), args.json)
            last = got
            n += 1
        return 0
    finally:
        session.close()
