"""`fleetsafe bench e2e`: command → limited-command latency and throughput, beside a bare relay.

For each fleet size, in the same run: the load generator (its own process) drives first a bare
zenoh relay (subscribe + republish, no logic; `bench_relay`) and then the supervisor
(`fleetsafe run`, its own process), with the same drones, rates and endpoint setup, `--repeat`
times interleaved; the medians and the ratios supervisor / relay are printed. Speed goals are
reported here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

from supervisor.arguments import Flatten, comma_list, number_in
from supervisor.service.config import parse_config
from supervisor.service.process import SupervisorProcess, free_port

TARGET_P99_MS = 5.0
TARGET_P50_RATIO = 1.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--drones", type=comma_list(number_in(1, 100_000, integer=True)), nargs="+",
        action=Flatten, help="fleet sizes, comma-separated (default 10,100,1000)",
    )  # fmt: skip
    parser.add_argument("--rate", type=float, default=50.0, help="commands per drone per second")
    parser.add_argument("--pose-rate", type=float, default=10.0, help="poses per drone per second")
    parser.add_argument(
        "--duration-s", "--duration", dest="duration", type=float, default=5.0,
        help="measured seconds per run (--duration: the old spelling)",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=int, default=3, help="interleaved relay/supervisor runs per size (median)"
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")


def _load(endpoint: str, n: int, args: argparse.Namespace) -> dict[str, Any]:
    out = subprocess.run(
        [
            sys.executable, "-m", "supervisor.service.bench_load", "--connect", endpoint,
            "--drones", str(n), "--rate", str(args.rate), "--pose-rate", str(args.pose_rate),
            "--duration", str(args.duration),
        ],
        capture_output=True, text=True, timeout=120 + 2 * args.duration,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"load generator failed:\n{out.stderr[-2000:]}")
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _relay(n: int, args: argparse.Namespace) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "supervisor.service.bench_relay", "--listen", endpoint],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        proc.stdout.readline()  # "relay ready"
        return _load(endpoint, n, args)
    finally:
        proc.terminate()
        proc.wait(10)


def _supervisor(n: int, args: argparse.Namespace) -> dict[str, Any]:
    port = free_port()
    config = parse_config(
        {
            "supervisor_id": "bench",
            "drones": [{"id": f"b{i}"} for i in range(n)],
            "sources": [{"id": "bench-cam", "timeout_s": 0.5}],
            "timeouts": {"pose_s": max(0.2, 2.0 / args.pose_rate)},
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
            "reject_log_interval_s": 60.0,
        },
        "<bench>",
    )
    with SupervisorProcess(config) as sp:
        sp.open_client().close()  # wait until it serves
        result = _load(sp.endpoint, n, args)
        result["status"] = _status_hint(sp)
    return result


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Each numeric figure's median over runs (other members from the last run)."""
    out = dict(runs[-1])
    for k, v in out.items():
        if isinstance(v, int | float) and not isinstance(v, bool):
            out[k] = float(np.median([r[k] for r in runs]))
    return out


def _status_hint(sp: SupervisorProcess) -> str:
    return "exited" if sp.proc is None or sp.proc.poll() is not None else "running"


def _row(n: int, r: dict[str, Any], s: dict[str, Any], rate: float) -> str:
    offered = n * rate
    ratio50 = s["p50_ms"] / r["p50_ms"] if r["p50_ms"] > 0 else float("nan")
    ratio99 = s["p99_ms"] / r["p99_ms"] if r["p99_ms"] > 0 else float("nan")
    thr = s["received_per_s"] / r["received_per_s"] if r["received_per_s"] > 0 else float("nan")
    return (
        f"{n:>6} {offered:>8.0f} {s['sent_per_s']:>8.0f} | "
        f"{r['p50_ms']:>6.2f} {r['p99_ms']:>7.2f} {r['received_per_s']:>8.0f} | "
        f"{s['p50_ms']:>6.2f} {s['p99_ms']:>7.2f} {s['received_per_s']:>8.0f} "
        f"{s['stale_per_s']:>7.0f} | "
        f"{ratio50:>5.2f} {ratio99:>5.2f} {thr:>5.2f} | "
        f"{r['host_p99_ms']:>5.1f} {s['host_p99_ms']:>5.1f}"
    )


def run(args: argparse.Namespace) -> int:
    sizes = [int(x) for x in args.drones or (10, 100, 1000)]
    print(
        f"fleetsafe bench e2e: {args.rate:g} Hz commands, {args.pose_rate:g} Hz poses, "
        f"{args.duration:g} s measured per run, {os.cpu_count()} CPUs (shared: expect noise)"
    )
    print(
        f"{'drones':>6} {'offered':>8} {'sent/s':>8} | {'relay p50':>6} {'p99':>7} {'recv/s':>8} | "
        f"{'sup p50':>6} {'p99':>7} {'recv/s':>8} {'hover/s':>7} | "
        f"{'p50×':>5} {'p99×':>5} {'thr×':>5} | {'host p99':>5} | p50× range"
    )
    results: list[dict[str, Any]] = []
    for n in sizes:
        relays, sups = [], []
        for _ in range(max(1, args.repeat)):  # interleaved, so both see the same drift in load
            relays.append(_relay(n, args))
            time.sleep(0.5)
            sups.append(_supervisor(n, args))
            time.sleep(0.5)
        relay, sup = _median(relays), _median(sups)
        ratios = [s["p50_ms"] / r["p50_ms"] for r, s in zip(relays, sups, strict=True)]
        results.append({"drones": n, "relay": relay, "supervisor": sup, "runs": len(sups)})
        print(
            _row(n, relay, sup, args.rate) + f" | {min(ratios):.2f}–{max(ratios):.2f}", flush=True
        )
    print(
        "latency in ms, arrival − command stamp (same host clock). recv/s: commands answered;\n"
        "hover/s: fail-safe zeros, the drone's pose or command already older than its timeout\n"
        "when decided (overload). ×: supervisor / relay. host p99: how late the load\n"
        "generator itself woke (p99, ms; relay run, supervisor run): the machine's scheduling\n"
        "noise, a floor under any p99 measured here. Each row: medians of --repeat interleaved\n"
        "relay and supervisor runs; p50× range: the per-run ratios.\n"
        f"Targets: p99 < {TARGET_P99_MS:g} ms, p50 within {TARGET_P50_RATIO:g}× the relay."
    )
    for r in results:
        s = r["supervisor"]
        ok99 = s["p99_ms"] < TARGET_P99_MS
        ok50 = s["p50_ms"] <= TARGET_P50_RATIO * r["relay"]["p50_ms"]
        kept = s["received_per_s"] >= 0.95 * r["drones"] * args.rate
        print(
            f"  {r['drones']:>5} drones: p99 target {'met' if ok99 else 'missed'}, "
            f"p50 ratio target {'met' if ok50 else 'missed'}, "
            f"{'sustained' if kept else 'NOT sustained'} the offered rate"
        )
    if args.json:
        print(json.dumps(results))
    return 0
