"""`fleetsafe bench fanout`: a bare zenoh relay's fan-out by how it publishes, in one run.

A minimal reproduction of the collapse explained in docs/zenoh-fanout.md. Three plain-zenoh
processes on loopback (`fanout_probe.py`, run by its path so they import nothing of fleetsafe):
a sender offers DRONES x RATE Hz small messages on `bench/d0/cmd`; a relay receives them and
republishes each on one of KEYS keys `bench/d<i>/out`, round robin; a receiver subscribes
`bench/*/out`. For each KEYS and each MODE, interleaved, it prints what the relay passed on
(count, fraction of what was sent, rate), its CPU per relayed message, its busiest thread, and
what the receiver got. Modes:

- `pub`: declared publishers, `Publisher.put` (what collapses);
- `str`: `Session.put` with the key as a string;
- `ke`: `Session.put` with declared key expressions;
- `pub+in`, `str+in`, `ke+in`: the same, and the relay also declares the inbound key
  expression(s) (`Session.declare_keyexpr`), which gives inbound keys a cached route in its
  routing tables.

Figures only; nothing here is asserted in a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from supervisor.arguments import comma_list, number_in
from supervisor.service.probe_procs import json_result, wait_ready
from supervisor.service.process import free_port

PROBE = Path(__file__).with_name("fanout_probe.py")
MODES = ("pub", "str", "ke", "pub+in", "str+in", "ke+in")
DRAIN_S = 1.0  # after the sender stops, what the relay still passes on counts too


def _mode(text: str) -> str:
    if text not in MODES:
        raise argparse.ArgumentTypeError(f"{text!r}: not one of {', '.join(MODES)}")
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--keys", type=comma_list(number_in(1, 100_000, integer=True)), default=[1, 100, 1000],
        help="relay's outbound keys, comma-separated (default 1,100,1000)",
    )  # fmt: skip
    parser.add_argument(
        "--modes", type=comma_list(_mode), default=["pub", "str", "pub+in"],
        help=f"any of {','.join(MODES)}, comma-separated (default pub,str,pub+in)",
    )  # fmt: skip
    parser.add_argument(
        "--drones", type=number_in(1, 100_000, integer=True), default=1000,
        help="messages per period (default 1000)",
    )  # fmt: skip
    parser.add_argument(
        "--rate", type=number_in(0.0, 10_000.0, low_open=True), default=50.0,
        help="Hz per drone (default 50)",
    )  # fmt: skip
    parser.add_argument(
        "--duration-s", "--duration", dest="duration", default=7.0,
        type=number_in(0.0, 3600.0, low_open=True), help="seconds sent per run (default 7)",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=1,
        help="interleaved rounds (default 1)",
    )  # fmt: skip
    parser.add_argument(
        "--inbound-keys", type=number_in(1, 100_000, integer=True), default=1,
        help="sender's keys bench/d<i>/cmd (default 1)",
    )  # fmt: skip
    parser.add_argument(
        "--per-key-receiver",
        action="store_true",
        help="receiver declares one subscriber per outbound key instead of bench/*/out",
    )
    parser.add_argument(
        "--python",
        default=sys.executable,
        help="interpreter for the three processes, e.g. a venv with another eclipse-zenoh "
        "(default: this one)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")


def _spawn(python: str, role: str, *argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [python, str(PROBE), role, *argv],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _one(keys: int, mode: str, args: argparse.Namespace) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    relay_mode = mode.removesuffix("+in")
    relay_argv = ["--listen", endpoint, "--keys", str(keys), "--mode", relay_mode]
    relay_argv += ["--inbound-keys", str(args.inbound_keys)]
    if mode.endswith("+in"):
        relay_argv.append("--declare-inbound")
    recv_argv = ["--connect", endpoint]
    if args.per_key_receiver:
        recv_argv += ["--per-key", str(keys)]
    procs: list[subprocess.Popen[str]] = []
    try:
        relay = _spawn(args.python, "relay", *relay_argv)
        procs.append(relay)
        wait_ready(relay, "relay")
        recv = _spawn(args.python, "recv", *recv_argv)
        procs.append(recv)
        wait_ready(recv, "receiver")
        load = os.getloadavg()[0]
        send = _spawn(
            args.python, "send", "--connect", endpoint, "--drones", str(args.drones), "--rate",
            str(args.rate), "--seconds", str(args.duration), "--inbound-keys",
            str(args.inbound_keys),
        )  # fmt: skip
        procs.append(send)
        sent = json_result(send, "sender", 60 + 2 * args.duration)
        time.sleep(DRAIN_S)
        for p in (relay, recv):
            p.terminate()
        relayed = json_result(relay, "relay", 30)
        received = json_result(recv, "receiver", 30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
    return {"keys": keys, "mode": mode, "load_1m": load, **sent, **relayed, **received}


def _zenoh_version(python: str) -> str:
    out = subprocess.run(
        [python, "-c", "import importlib.metadata as m; print(m.version('eclipse-zenoh'))"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    return out.stdout.strip() or "?"


def _row(r: dict[str, Any]) -> str:
    frac = r["relayed"] / r["sent"] if r["sent"] else float("nan")
    us = 1e6 * r["cpu_s"] / r["relayed"] if r["relayed"] else float("nan")
    p50 = "-" if r["p50_ms"] is None else f"{r['p50_ms']:.1f}"
    p99 = "-" if r["p99_ms"] is None else f"{r['p99_ms']:.1f}"
    return (
        f"{r['keys']:>5} {r['mode']:>6} | {r['sent']:>8} {r['relayed']:>8} {100 * frac:>5.1f}% "
        f"{r['relayed_per_s']:>8.0f} | {us:>6.1f} {r['busiest_thread']:>8} "
        f"{r['busiest_thread_cpu_s']:>5.2f} | {r['received']:>8} {p50:>8} {p99:>8} | "
        f"{r['load_1m']:>5.2f}"
    )


def run(args: argparse.Namespace) -> int:
    keys = [int(k) for k in args.keys]
    modes = list(args.modes)
    version = _zenoh_version(args.python)
    receiver = "one subscriber per key" if args.per_key_receiver else "bench/*/out"
    print(
        f"fleetsafe bench fanout: eclipse-zenoh {version}, peer mode, TCP loopback; "
        f"{args.drones} x {args.rate:g} Hz on {args.inbound_keys} inbound key(s) for "
        f"{args.duration:g} s; receiver: {receiver}; {os.cpu_count()} CPUs (shared: expect noise)"
    )
    print(
        f"{'keys':>5} {'mode':>6} | {'sent':>8} {'relayed':>8} {'frac':>6} {'relay/s':>8} | "
        f"{'µs cpu':>6} {'busiest':>8} {'cpu s':>5} | {'received':>8} {'p50 ms':>8} "
        f"{'p99 ms':>8} | {'load':>5}"
    )
    results: list[dict[str, Any]] = []
    for _ in range(max(1, args.repeat)):
        for n in keys:
            for mode in modes:  # interleaved, so each mode sees the same drift in load
                r = _one(n, mode, args)
                results.append(r)
                print(_row(r), flush=True)
                time.sleep(0.5)
    print(
        "relayed: what the relay passed on (until 1 s after the sender stopped); frac: of what\n"
        "was sent; relay/s: over the relay's busy span. µs cpu: the relay process's CPU time\n"
        "(all threads) per relayed message; busiest: its busiest thread and that thread's CPU\n"
        "seconds (rx-N: the transport's receive task, where inbound routing runs). received and\n"
        "p50/p99 (arrival - send stamp, last 3/4 of arrivals): at the receiver. load: 1-minute\n"
        "load average when the run started. See docs/zenoh-fanout.md."
    )
    if args.json:
        print(json.dumps(results))
    return 0
