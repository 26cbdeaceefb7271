"""`fleetsafe bench scale`: the fleet size 1, 2 and 3 supervisor shards serve at 50 Hz.

For each shard count, a router (`fleetsafe router`) and that many shards
(`python -m supervisor.deploy.shard`) start on loopback; once every shard sees all the others,
the service's load generator (`bench e2e`'s sender and receiver, each its own process) drives N
drones at `--rate` through the router, and the CPU time of the shards (with their writers: each
records unless `--no-record`) and of the router is read over the measured window. A size is
*served* when the limited commands that come back reach `--min-served` of the commands sent
and their p99 latency (arrival minus the command's stamp) stays under `--p99-ms`. Every size is
tried for every shard count (a loaded machine can fail a small size and pass a larger one); the
largest size served is reported.

Every process shares this machine's cores, the load generator and the router included, so the
figures are the machine's, not a shard's. Speed goals are printed, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from supervisor.arguments import Flatten, add_rate_arguments, comma_list, number_in
from supervisor.service.bench import drive
from supervisor.service.config import parse_config
from supervisor.service.process import free_port, write_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--shards",
        type=comma_list(number_in(1, 16, integer=True)),
        nargs="+",
        action=Flatten,
        help="shard counts, comma-separated (default: 1,2,3)",
    )
    parser.add_argument(
        "--drones",
        type=comma_list(number_in(1, 100_000, integer=True)),
        nargs="+",
        action=Flatten,
        help="fleet sizes, comma-separated (default: 50,100,150,200,300,400)",
    )
    add_rate_arguments(parser)
    parser.add_argument(
        "--duration-s",
        "--duration",  # the old spelling, kept for scripts
        dest="duration",
        type=number_in(0.0, 600.0, low_open=True),
        default=3.0,
        help="measured seconds per run (--duration: the old spelling)",
    )
    parser.add_argument("--p99-ms", type=float, default=100.0, help="latency bound for 'served'")
    parser.add_argument("--min-served", type=float, default=0.95, help="fraction of offered")
    parser.add_argument(
        "--subscribe", choices=["per-drone", "wildcard"], default="per-drone",
        help="how shards subscribe to inputs (see supervisor.deploy.shard_subscriptions)",
    )  # fmt: skip
    parser.add_argument(
        "--no-record", action="store_true",
        help="run the shards without recording (by default each records, as deployed)",
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")


class _Child:
    """A subprocess whose stdout lines are queued by a reader thread."""

    def __init__(self, args: list[str], log: Path) -> None:
        with log.open("w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, *args], stdout=subprocess.PIPE, stderr=err, text=True
            )
        self.lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)

    def wait_for(self, text: str, deadline: float) -> str:
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            if text in line:
                return line
        raise RuntimeError(f"{self.proc.args!r}: no {text!r} line")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def trial(shards: int, drones: int, args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    config = parse_config(
        {
            "supervisor_id": "s1",
            "drones": [{"id": f"b{i}"} for i in range(drones)],
            "sources": [{"id": "bench-cam", "timeout_s": 0.5}],
            "timeouts": {"pose_s": max(0.2, 2.0 / args.pose_rate)},
            "zenoh": {"mode": "client", "listen": []},
            "reject_log_interval_s": 60.0,
        },
        "<bench scale>",
    )
    path = write_config(config, tmp / "fleet.toml")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    children: list[_Child] = []
    try:
        router = _Child(["-m", "supervisor.cli", "router", "--listen", endpoint], tmp / "r.log")
        children.append(router)
        router.wait_for("ready", time.monotonic() + 20)
        ids = [f"s{i + 1}" for i in range(shards)]
        for sid in ids:
            cmd = ["-m", "supervisor.cli", "shard", "--config", str(path), "--supervisor-id",
                   sid, "--connect", endpoint, "--subscribe", args.subscribe]  # fmt: skip
            if not args.no_record:  # each shard's log and its writer process, as deployed
                cmd += ["--record", str(tmp / "logs")]  # the shard logs to logs/<its id>
            children.append(_Child(cmd, tmp / f"{sid}.log"))
        deadline = time.monotonic() + 60 + drones / 100
        for child in children[1:]:  # every shard sees all: its last event lists them all
            want = json.dumps(ids)[1:-1]
            child.wait_for(want, deadline)
        shard_pids = [c.proc.pid for c in children[1:]]
        result = drive(endpoint, shard_pids, drones, args, other_pids=[router.proc.pid])
    finally:
        for child in reversed(children):
            child.stop()
    result["shards"] = shards
    result["drones"] = drones
    result["served_fraction"] = result["answered"]
    result["served"] = bool(
        result["served_fraction"] >= args.min_served and result["p99_ms"] <= args.p99_ms
    )
    return result


def run(args: argparse.Namespace) -> int:
    counts = [int(x) for x in args.shards or (1, 2, 3)]
    sizes = sorted(int(x) for x in args.drones or (50, 100, 150, 200, 300, 400))
    print(
        f"fleetsafe bench scale: {args.rate:g} Hz commands, served = >= "
        f"{args.min_served:.0%} returned with p99 <= {args.p99_ms:g} ms; "
        f"{os.cpu_count()} CPUs shared by router, shards and load generator; "
        f"{args.subscribe} subscriptions; recording {'off' if args.no_record else 'on'}"
    )
    print(
        f"{'shards':>6} {'drones':>6} {'offered/s':>9} {'answered':>8} {'hovers':>6} "
        f"{'p50 ms':>7} {'p99 ms':>7} {'µs/cmd':>7} {'router':>7} {'cmd/s/core':>10}  served"
    )
    results: list[dict[str, Any]] = []
    best: dict[int, dict[str, Any] | None] = {}
    for k in counts:
        best[k] = None
        for n in sizes:
            with tempfile.TemporaryDirectory(prefix="fleetsafe-scale-") as tmp:
                r = trial(k, n, args, Path(tmp))
            results.append(r)
            per_core = 1e6 / r["cpu_us"] if r["cpu_us"] > 0 else float("nan")
            print(
                f"{k:>6} {n:>6} {r['offered_per_s']:>9.0f} {r['answered']:>8.1%} "
                f"{r['hovers']:>6.0f} {r['p50_ms']:>7.2f} {r['p99_ms']:>7.2f} "
                f"{r['cpu_us']:>7.1f} {r['cpu_other_us']:>7.1f} {per_core:>10.0f}  "
                f"{'yes' if r['served'] else 'no'}",
                flush=True,
            )
            if r["served"]:
                best[k] = dict(r)
    for k, top in best.items():
        if top is None:
            print(f"  {k} shard(s): not even {sizes[0]} drones served")
        else:
            print(
                f"  {k} shard(s): {top['drones']} drones served at {args.rate:g} Hz, "
                f"p99 {top['p99_ms']:.2f} ms"
            )
    print(
        "µs/cmd: CPU time of the shards and their writers per served command; router: the\n"
        "router's per served command; cmd/s/core: served commands one core carries at that\n"
        "cost (shards + writers), the figure to plan with (docs/deploy.md, section 7)."
    )
    if args.json:
        print(json.dumps(results))
    return 0
