"""`fleetsafe bench e2e`: the supervisor as deployed, beside a bare relay, in CPU time and latency.

For each fleet size, `--repeat` times interleaved, two runs with the same load:
- a bare zenoh relay (`bench_relay`: through the service's own transport, set up as the
  supervisor sets it up, each command republished on its drone's `cmd_vel_limited` key, no
  logic);
- `fleetsafe run --config FILE --record DIR` (recording on unless `--no-record`), from a
  fleet config file written for the run, with N JSON drones and default timeouts.

The load generator is two processes of its own: a sender (`bench_send`: commands at `--rate`,
poses at `--pose-rate`, a 10 Hz detector heartbeat) and a receiver (`bench_recv`: every limited
command, stamped on arrival). This process only starts them and reads, over the measured window,
the CPU time (utime + stime, all threads, from /proc) of the server process and of its child
processes (the recorder's writer). CPU time per served command is the figure to plan capacity
with: it does not move with the machine's other load the way latency does. Speed goals are
reported here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from supervisor.arguments import Flatten, add_rate_arguments, comma_list, number_in
from supervisor.service import status_rates
from supervisor.service.config import FleetConfig, parse_config
from supervisor.service.proc_cpu import ProcessCpu
from supervisor.service.process import SupervisorProcess, free_port

WARMUP_S = 1.5
TARGET_CPU_RATIO = 2.0  # CPU per served command (decision process + writer) / relay's per message
# the fleet target (issue 20): this many drones with at least this fraction answered by served
# commands, no fail-safe hover, and p99 at most the relay's p99 at the same size plus the margin
FLEET_TARGET_DRONES = 500
TARGET_ANSWERED = 0.98
TARGET_P99_MARGIN_MS = 5.0


def add_load_arguments(parser: argparse.ArgumentParser) -> None:
    """The load generator's rates and the supervisor's recording: shared by the benches that
    drive `fleetsafe run` with `drive` (this one and bench_capacity)."""
    add_rate_arguments(parser)
    parser.add_argument(
        "--no-record", action="store_true", help="run the supervisor without its recorder"
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--drones", type=comma_list(number_in(1, 100_000, integer=True)), nargs="+",
        action=Flatten, help="fleet sizes, comma-separated (default 10,100,1000)",
    )  # fmt: skip
    parser.add_argument(
        "--duration-s", "--duration", dest="duration", default=5.0,
        type=number_in(0.0, 3600.0, low_open=True),
        help="measured seconds per run (--duration: the old spelling)",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=1,
        help="interleaved relay/supervisor runs per size (median)",
    )  # fmt: skip
    add_load_arguments(parser)


def fleet_config(n: int, port: int) -> FleetConfig:
    """What a user writes for N JSON drones and one camera: every other field its default."""
    return parse_config(
        {
            "supervisor_id": "bench",
            "drones": [{"id": f"b{i}"} for i in range(n)],
            "sources": [{"id": "bench-cam", "timeout_s": 0.5}],
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        },
        "<bench>",
    )


def _start(module: str, *argv: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", f"supervisor.service.{module}", *argv],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    if proc.stdout.readline().strip() not in ("ready", "relay ready"):
        proc.kill()
        raise RuntimeError(f"{module} failed:\n{proc.communicate()[1][-2000:]}")
    return proc


def _json_line(proc: subprocess.Popen[str], timeout_s: float) -> dict[str, Any]:
    out, err = proc.communicate(timeout=timeout_s)
    if proc.returncode != 0 or not out.strip():
        raise RuntimeError(f"{proc.args!r} failed ({proc.returncode}):\n{err[-2000:]}")
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


def _tell(proc: subprocess.Popen[str], *values: int | float) -> None:
    assert proc.stdin is not None
    proc.stdin.write(" ".join(str(v) for v in values) + "\n")
    proc.stdin.flush()


def drive(
    endpoint: str,
    server_pids: Sequence[int],
    n: int,
    args: argparse.Namespace,
    other_pids: Sequence[int] = (),
    status: Callable[[], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """One measured run against servers already listening behind `endpoint`. The sender and the
    receiver start, say they are ready, and only then are told when the run begins. CPU:
    `server_pids` (and their child processes, the writers) per served command; `other_pids`
    (a router) apart. `status`: the server's status, read at both ends of the window for the
    decision loop's busy fraction (`loop_busy`)."""
    recv = _start("bench_recv", "--connect", endpoint)
    send = _start(
        "bench_send", "--connect", endpoint, "--drones", str(n), "--rate", str(args.rate),
        "--pose-rate", str(args.pose_rate),
    )  # fmt: skip
    t0 = time.time_ns() + int(0.3e9)  # the sender's first tick
    w0 = t0 + int(WARMUP_S * 1e9)
    w1 = w0 + int(args.duration * 1e9)
    _tell(recv, w0, w1, w1 + int(0.5e9))
    _tell(send, t0, (w1 - t0) / 1e9, w0)
    cpus = [ProcessCpu(pid) for pid in server_pids]
    others = [ProcessCpu(pid) for pid in other_pids]
    time.sleep(max(0.0, (w0 - time.time_ns()) / 1e9))
    before = [c.sample() for c in cpus]
    before_other = sum(c.sample().main_s for c in others)
    st0 = status() if status is not None else {}
    time.sleep(max(0.0, (w1 - time.time_ns()) / 1e9))
    after = [c.sample() for c in cpus]
    after_other = sum(c.sample().main_s for c in others)
    st1 = status() if status is not None else {}
    timeout = 60.0 + args.duration
    sent = _json_line(send, timeout)
    got = _json_line(recv, timeout)
    got["offered_per_s"] = sent["sent_in_window"] / args.duration
    got["host_p99_ms"] = sent["host_p99_ms"]
    got["host_max_ms"] = sent["host_max_ms"]
    got["load_cores"] = sent["cpu_per_s"] + got["cpu_per_s"]  # the load generator's own share
    got["cpu_main_s"] = sum(a.main_s - b.main_s for a, b in zip(after, before, strict=True))
    got["cpu_children_s"] = sum(
        a.children_s - b.children_s for a, b in zip(after, before, strict=True)
    )
    got["cpu_other_s"] = after_other - before_other
    served = max(got["served"], 1)
    got["cpu_other_us"] = got["cpu_other_s"] / served * 1e6
    got["cpu_main_us"] = got["cpu_main_s"] / served * 1e6
    got["cpu_children_us"] = got["cpu_children_s"] / served * 1e6
    got["cpu_us"] = got["cpu_main_us"] + got["cpu_children_us"]
    got["answered"] = got["served"] / max(sent["sent_in_window"], 1)
    got["loop_busy"] = loop_busy(st0, st1)
    got["loop_on_cpu"], got["loop_waiting_for_cpu"] = loop_thread(st0, st1)
    got["superseded"] = superseded(st0, st1)
    got["superseded_fraction"] = got["superseded"] / max(sent["sent_in_window"], 1)
    return got


def superseded(before: dict[str, Any], after: dict[str, Any]) -> float:
    """Inputs replaced in the inbox by a newer one on the same key before the loop took them,
    between two status reads (NaN without both): an older command superseded so is never
    answered, by design (the freshest input is served), so it is answered-fraction lost."""
    try:
        return float(after["loop"]["inbox_superseded"] - before["loop"]["inbox_superseded"])
    except (KeyError, TypeError):
        return float("nan")


def loop_busy(before: dict[str, Any], after: dict[str, Any]) -> float:
    """The decision loop's busy fraction between two status reads (NaN without both)."""
    try:
        busy_s = after["loop"]["busy_s"] - before["loop"]["busy_s"]
        wall_s = after["uptime_s"] - before["uptime_s"]
    except (KeyError, TypeError):
        return float("nan")
    return busy_s / wall_s if wall_s > 0 else float("nan")


def loop_thread(before: dict[str, Any], after: dict[str, Any]) -> tuple[float, float]:
    """The decision loop thread's time on a CPU and runnable but waiting for one, as fractions
    of the window between two status reads (NaN where unknown)."""
    if not before or not after:
        return float("nan"), float("nan")
    x = status_rates.load(after, before)
    return x.loop_on_cpu_fraction, x.loop_waiting_fraction


def relay_run(n: int, args: argparse.Namespace) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = _start("bench_relay", "--listen", endpoint, "--drones", str(n))
    try:
        return drive(endpoint, [proc.pid], n, args)
    finally:
        proc.terminate()
        proc.wait(10)


def supervisor_run(n: int, args: argparse.Namespace) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="fleetsafe-bench-") as tmp:
        record = None if args.no_record else Path(tmp) / "logs"
        argv = [] if record is None else ["--record", str(record)]
        with SupervisorProcess(fleet_config(n, free_port()), extra_args=argv) as sp:
            sp.open_client().close()  # wait until it serves
            assert sp.proc is not None
            result = drive(sp.endpoint, [sp.proc.pid], n, args, status=sp.status)
            result["status"] = sp.status()
        if record is not None:
            result["log_bytes"] = sum(f.stat().st_size for f in record.glob("*.mcap"))
    return result


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Each numeric figure's median over runs (other members from the last run)."""
    out = dict(runs[-1])
    for k, v in out.items():
        if isinstance(v, int | float) and not isinstance(v, bool):
            out[k] = float(np.median([r[k] for r in runs]))
    return out


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


HEADER = (
    f"{'drones':>6} {'offered/s':>9} | {'relay ans':>9} {'p50':>6} {'p99':>7} {'µs/msg':>6} | "
    f"{'sup ans':>7} {'hovers':>6} {'p50':>6} {'p99':>7} {'µs/cmd':>6} {'+writer':>7} | "
    f"{'p50×':>5} {'p99×':>5} {'cpu×':>5}"
)


def row_line(n: int, r: dict[str, Any], s: dict[str, Any]) -> str:
    cpu_ratio = _ratio(s["cpu_us"], r["cpu_main_us"])
    return (
        f"{n:>6} {s['offered_per_s']:>9.0f} | {r['answered']:>9.1%} {r['p50_ms']:>6.2f} "
        f"{r['p99_ms']:>7.2f} {r['cpu_main_us']:>6.1f} | {s['answered']:>7.1%} {s['hovers']:>6.0f} "
        f"{s['p50_ms']:>6.2f} {s['p99_ms']:>7.2f} {s['cpu_main_us']:>6.1f} "
        f"{s['cpu_children_us']:>7.1f} | {_ratio(s['p50_ms'], r['p50_ms']):>5.2f} "
        f"{_ratio(s['p99_ms'], r['p99_ms']):>5.2f} {cpu_ratio:>5.2f}"
    )


def fleet_target(s: dict[str, Any], r: dict[str, Any]) -> str:
    """Issue 20's fleet target, judged on one row: each part met or missed."""
    bound_ms = r["p99_ms"] + TARGET_P99_MARGIN_MS
    parts = [
        (f"≥ {TARGET_ANSWERED:.0%} answered", s["answered"] >= TARGET_ANSWERED),
        ("0 fail-safe hovers", s["hovers"] == 0),
        (f"p99 ≤ the relay's + {TARGET_P99_MARGIN_MS:g} ms ({bound_ms:.1f})",
         s["p99_ms"] <= bound_ms),
    ]  # fmt: skip
    said = "; ".join(f"{text}: {'met' if ok else 'missed'}" for text, ok in parts)
    return f"{FLEET_TARGET_DRONES}-drone target: {said}"


def _who_hovers(s: dict[str, Any]) -> str:
    if not s["hovers"] and not s["drones_only_hovering_count"]:
        return ""
    names = ", ".join(s["drones_only_hovering"])
    more = s["drones_only_hovering_count"] - len(s["drones_only_hovering"])
    return (
        f"         hovers by reason {s['hovers_by_reason']}; {s['drones_with_hovers']:.0f} drones "
        f"hovered at least once; {s['drones_served']:.0f} of {s['drones_heard']:.0f} heard were "
        f"served; only hovering: {names or 'none'}{f' (+{more:.0f})' if more > 0 else ''}"
    )


def _over_time(s: dict[str, Any], offered_per_s: float) -> str:
    """For a run of 10 s or more: the answered fraction second by second, worst and median, so
    a long run's shortfall shows as steady or as dips."""
    each = s.get("served_each_s") or []
    if len(each) < 10 or offered_per_s <= 0:
        return ""
    frac = sorted(x / offered_per_s for x in each)
    return (
        f"         answered second by second: worst {frac[0]:.1%}, median "
        f"{frac[len(frac) // 2]:.1%}, best {frac[-1]:.1%} ({len(frac)} s)"
    )


def run(args: argparse.Namespace) -> int:
    sizes = [int(x) for x in args.drones or (10, 100, 1000)]
    print(
        f"fleetsafe bench e2e: {args.rate:g} Hz commands, {args.pose_rate:g} Hz poses, "
        f"{args.duration:g} s measured per run, recording {'off' if args.no_record else 'on'}, "
        f"{os.cpu_count()} CPUs shared by server, sender and receiver; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(HEADER, flush=True)
    results: list[dict[str, Any]] = []
    for n in sizes:
        relays, sups = [], []
        for _ in range(max(1, args.repeat)):  # interleaved, so both see the same drift in load
            relays.append(relay_run(n, args))
            sups.append(supervisor_run(n, args))
        relay, sup = _median(relays), _median(sups)
        results.append({"drones": n, "relay": relay, "supervisor": sup, "runs": len(sups)})
        print(row_line(n, relay, sup), flush=True)
        line = _who_hovers(sup)
        if line:
            print(line, flush=True)
        line = _over_time(sup, n * args.rate)
        if line:
            print(line, flush=True)
        print(
            f"         load generator used {relay['load_cores']:.2f} / {sup['load_cores']:.2f} "
            f"cores (relay run / supervisor run) of {os.cpu_count()}, its sender at worst "
            f"{relay['host_max_ms']:.0f} / {sup['host_max_ms']:.0f} ms late; the decision "
            f"loop busy {sup['loop_busy']:.0%} of the window"
            f"{status_rates.loop_split(sup['loop_on_cpu'], sup['loop_waiting_for_cpu'])}; "
            "inputs superseded in its inbox: "
            f"{sup['superseded_fraction']:.1%} of the commands sent",
            flush=True,
        )
    print(
        "ans: served commands received / commands sent in the window (hovers are not served).\n"
        "hovers: fail-safe zeros (stale or invalid pose or command when decided). p50/p99: ms,\n"
        "arrival − command stamp, same host clock. µs/msg, µs/cmd: CPU time (utime + stime, all\n"
        "threads) of the relay per relayed message, of the supervisor's decision process per\n"
        "served command; +writer: its recorder's writer process. ×: supervisor / relay; cpu× is\n"
        "(decision process + writer) / relay. busy: the decision loop's wall time in its work\n"
        "over the window (status `loop.busy_s`): near 100 % every input waits for a whole\n"
        "iteration, whatever the CPU per command; on a CPU / waiting for one: the loop thread's\n"
        "time running and runnable but waiting for a core (its schedstat, status\n"
        "`loop.thread_on_cpu_s` / `thread_waiting_for_cpu_s`): waiting says the box is short of\n"
        "cores. superseded: inputs replaced in the inbox by a\n"
        "newer one on the same key before the loop took them (status `loop.inbox_superseded`),\n"
        "as a fraction of the commands sent; a superseded command is never answered (the\n"
        "freshest is served instead), so it is answered fraction lost to long iterations.\n"
        f"Target: cpu× ≤ {TARGET_CPU_RATIO:g} (safety costs no more than one more transport hop)."
    )
    for r in results:
        s = r["supervisor"]
        cpu_ratio = _ratio(s["cpu_us"], r["relay"]["cpu_main_us"])
        print(
            f"  {r['drones']:>5} drones: cpu× {cpu_ratio:.2f} "
            f"({'met' if cpu_ratio <= TARGET_CPU_RATIO else 'missed'}), "
            f"{s['answered']:.1%} answered, {s['hovers']:.0f} hovers, p99 {s['p99_ms']:.1f} ms "
            f"(relay {r['relay']['p99_ms']:.1f})"
        )
        if r["drones"] == FLEET_TARGET_DRONES:
            print("         " + fleet_target(s, r["relay"]))
    if args.json:
        print(json.dumps(results))
    return 0
