"""The floor's comparison, runnable without fleetsafe: a bare relay against a minimal supervisor.

`fleetsafe bench floor` is this module. It also runs by its path, with nothing of fleetsafe on
the interpreter's path, so that the comparison can be reproduced (and sent upstream) from four
files copied into an empty directory and an interpreter with zenoh (and msgspec, for `+native`):

    mkdir floor
    cp supervisor/service/{floor_compare,floor_probe,floor_writer,probe_procs}.py floor/
    python -m venv v && v/bin/pip install eclipse-zenoh==1.10.2 msgspec
    v/bin/python floor/floor_compare.py --drones 500 --repeat 5 \
        --variants relay,minimal,minimal+native,minimal+native+framechain

For each size, round and variant it starts four processes of `floor_probe.py` on TCP loopback
(multicast scouting off, a free port): the middle (the relay or the minimal, peer, listening),
a receiver and a sender (clients), and for a recording minimal its writer (`floor_writer.py`);
it then reads the minimal's log back and checks its hash chain. What each role does and what
each variant changes is in floor_probe.py's docstring; the figures and what they imply are in
docs/service.md, "The floor". Figures only: nothing here is asserted in a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

if __package__:
    from supervisor.service.probe_procs import free_port, json_result, wait_ready
else:  # run by its path: the file beside this one
    from probe_procs import free_port, json_result, wait_ready  # type: ignore[no-redef]

PROBE = Path(__file__).with_name("floor_probe.py")
WRITER = Path(__file__).with_name("floor_writer.py")
OPTIONS = {
    "str": ["--put", "str"],
    "cb": ["--input", "callback"],
    "item": ["--handoff", "item"],
    "10ms": ["--handoff", "10ms"],
    "norec": ["--no-record"],
    "framechain": ["--chain", "frame"],
    "native": ["--parse", "native"],
    "rx": ["--upto", "receive"],
    "parse": ["--upto", "parse"],
}
START_DELAY_S = 1.0
Number = Callable[..., Callable[[str], Any]]  # (low, high, *, integer, low_open) -> type
Listing = Callable[[Callable[[str], Any]], Callable[[str], Any]]  # item type -> list type


def variant(text: str) -> str:
    role, *opts = text.split("+")
    if role not in ("relay", "minimal") or any(o not in OPTIONS for o in opts):
        raise argparse.ArgumentTypeError(
            f"{text!r}: not relay or minimal with any of +{', +'.join(OPTIONS)}"
        )
    if role == "relay" and set(opts) - {"str", "cb"}:
        raise argparse.ArgumentTypeError(f"{text!r}: the relay records nothing")
    return text


def _plain_number(
    low: float, high: float, *, integer: bool = False, low_open: bool = False
) -> Callable[[str], Any]:
    """Run by path: a number, unchecked (`fleetsafe bench floor` checks the ranges)."""
    return int if integer else float


def _plain_list(item: Callable[[str], Any]) -> Callable[[str], list[Any]]:
    return lambda text: [item(p.strip()) for p in text.split(",") if p.strip()]


def add_arguments(
    parser: argparse.ArgumentParser,
    number_in: Number = _plain_number,
    comma_list: Listing = _plain_list,
) -> None:
    """The comparison's options; `fleetsafe bench floor` passes its range-checking types."""
    parser.add_argument(
        "--drones", type=comma_list(number_in(1, 100_000, integer=True)), default=[100, 500],
        help="fleet sizes, comma-separated (default 100,500)",
    )  # fmt: skip
    parser.add_argument(
        "--variants", type=comma_list(variant), default=["relay", "minimal"],
        help="middle processes run in turn for each size, e.g. relay,minimal,minimal+norec "
        "(default relay,minimal; see floor_probe.py's docstring)",
    )  # fmt: skip
    parser.add_argument(
        "--duration-s", "--duration", dest="duration", default=8.0,
        type=number_in(0.0, 3600.0, low_open=True), help="measured window, s (default 8)",
    )  # fmt: skip
    parser.add_argument(
        "--warm-s", type=number_in(0.0, 60.0), default=2.0,
        help="load before the window opens, s (default 2)",
    )  # fmt: skip
    parser.add_argument(
        "--rate", type=number_in(0.0, 1000.0, low_open=True), default=50.0,
        help="commands per drone per s (default 50)",
    )  # fmt: skip
    parser.add_argument(
        "--pose-rate", type=number_in(0.0, 1000.0, low_open=True), default=10.0,
        help="poses per drone per s (default 10)",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=1,
        help="interleaved rounds (default 1)",
    )  # fmt: skip
    parser.add_argument("--steps", action="store_true", help="also time minimal's steps in process")
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")


def _spawn(role: str, *argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, str(PROBE), role, *argv],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _one(drones: int, name: str, args: argparse.Namespace, log: Path) -> dict[str, Any]:
    role, *opts = name.split("+")
    common = ["--endpoint", f"tcp/127.0.0.1:{free_port()}", "--drones", str(drones)]
    middle_argv = [*common, "--log", str(log)] + [a for o in opts for a in OPTIONS[o]]
    procs: list[subprocess.Popen[str]] = []
    try:
        middle = _spawn(role, *middle_argv)
        procs.append(middle)
        wait_ready(middle, role)
        recv = _spawn("recv", *common)
        procs.append(recv)
        wait_ready(recv, "receiver")
        send = _spawn("send", *common, "--rate", str(args.rate), "--pose-rate", str(args.pose_rate))
        procs.append(send)
        wait_ready(send, "sender")
        load = os.getloadavg()[0]
        line = f"{time.time_ns() + int(START_DELAY_S * 1e9)} {args.warm_s} {args.duration}\n"
        for p in procs:
            assert p.stdin is not None
            p.stdin.write(line)
            p.stdin.flush()
        timeout_s = 60 + 2 * (args.warm_s + args.duration)
        sent = json_result(send, "sender", timeout_s)
        mid = json_result(middle, role, timeout_s)
        got = json_result(recv, "receiver", timeout_s)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
    r = {"drones": drones, "variant": name, "load_1m": load, **sent, **got, **mid}
    if role == "minimal" and "norec" not in opts:
        verify = subprocess.Popen(
            [sys.executable, str(WRITER), "verify", "--log", str(log)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        r["log"] = json_result(verify, "verify", 120)
    return r


def _us(cpu_s: float | None, n: int) -> float:
    return 1e6 * cpu_s / n if cpu_s is not None and n else float("nan")


def _row(r: dict[str, Any], relay_us: float) -> str:
    mid_us = _us(r["cpu_s"], r["handled"])
    w_us = _us(r.get("writer_cpu_s"), r["handled"]) if "writer_cpu_s" in r else 0.0
    ratio = (mid_us + w_us) / relay_us if relay_us == relay_us else float("nan")
    r["us_per_cmd"], r["writer_us_per_cmd"], r["ratio_to_relay"] = mid_us, w_us, ratio
    r["main_us_per_cmd"] = _us(r["main_thread_cpu_s"], r["handled"])
    sent = r["sent_in_window"] or 1
    p50 = "-" if r["p50_ms"] is None else f"{r['p50_ms']:.1f}"
    p99 = "-" if r["p99_ms"] is None else f"{r['p99_ms']:.1f}"
    log = r.get("log")
    chain = "-" if log is None else ("ok" if log["chain_ok"] else "BROKEN")
    return (
        f"{r['drones']:>6} {r['variant']:>14} | {r['sent_in_window']:>7} "
        f"{100 * r['received_served'] / sent:>6.1f}% {r['received_hovers']:>6} | {p50:>6} "
        f"{p99:>6} | {r['handled']:>7} {mid_us:>6.1f} {r['main_us_per_cmd']:>5.1f} {w_us:>6.1f} "
        f"| {ratio:>5.2f} {chain:>5} | "
        f"{r['load_1m']:>5.2f}"
    )


def _summary(results: list[dict[str, Any]]) -> None:
    print("per size and variant, over the rounds: median [min-max]")
    keys = list(dict.fromkeys((r["drones"], r["variant"]) for r in results))
    keys.sort(key=lambda k: k[0])  # stable: variants stay in the order they ran
    for drones, name in keys:
        rows = [r for r in results if (r["drones"], r["variant"]) == (drones, name)]

        def span(field: str, rows: list[dict[str, Any]] = rows) -> str:
            xs = [r[field] for r in rows if r[field] == r[field]]
            if not xs:
                return "-"
            return f"{statistics.median(xs):.2f} [{min(xs):.2f}-{max(xs):.2f}]"

        print(
            f"{drones:>6} {name:>14}: µs/cmd {span('us_per_cmd')}, writer "
            f"{span('writer_us_per_cmd')}, ratio {span('ratio_to_relay')}; main thread "
            f"{span('main_us_per_cmd')} µs/cmd"
        )


def _zenoh_version() -> str:
    from importlib import metadata

    return metadata.version("eclipse-zenoh")


def run(args: argparse.Namespace) -> int:
    print(
        f"bench floor: eclipse-zenoh {_zenoh_version()}, Python {sys.version.split()[0]}, TCP "
        f"loopback, middle in peer mode, sender and receiver clients; {args.rate:g} Hz commands + "
        f"{args.pose_rate:g} Hz poses per drone; window {args.duration:g} s after "
        f"{args.warm_s:g} s; {os.cpu_count()} CPUs (shared: expect noise)"
    )
    print(
        f"{'drones':>6} {'variant':>14} | {'sent':>7} {'served':>7} {'hovers':>6} | "
        f"{'p50ms':>6} {'p99ms':>6} | {'handled':>7} {'µs/cmd':>6} {'main':>5} {'writer':>6} | "
        f"{'ratio':>5} {'chain':>5} | {'load':>5}"
    )
    results: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="fleetsafe-floor-") as tmp:
        for round_ in range(int(args.repeat)):
            for drones in (int(d) for d in args.drones):
                relays: dict[str, float] = {}  # put mode -> the relay's µs per message
                for name in args.variants:
                    log = Path(tmp) / f"{round_}-{drones}-{name}.log"
                    r = _one(drones, name, args, log)
                    put = "str" if "+str" in name else "pub"
                    if name.startswith("relay"):
                        relays.setdefault(put, _us(r["cpu_s"], r["handled"]))
                    relay_us = relays.get(put, relays.get("pub", float("nan")))
                    print(_row(r, relay_us), flush=True)
                    results.append(r)
                    log.unlink(missing_ok=True)
                    time.sleep(0.5)
    if args.repeat > 1:
        _summary(results)
    print(
        "served: limited commands (not hovers) the receiver got in the window / commands sent\n"
        "in it; hovers: fail-safe replies; p50/p99: arrival - command stamp. handled: what the\n"
        "middle relayed or served in the window; µs/cmd: its CPU (all threads) per handled\n"
        "command; main: the share of its main thread (the loop), the rest is zenoh's threads;\n"
        "writer: the writer process's CPU per served command; ratio: (µs/cmd + writer) / the\n"
        "relay's µs/msg at the same size in the same round (the first relay that puts the same\n"
        "way, +str or not, else the first relay). chain: the log read back, hash chain checked.\n"
        'See docs/service.md, "The floor".'
    )
    if args.steps:
        out = subprocess.run(
            [sys.executable, str(PROBE), "steps"], capture_output=True, text=True, timeout=300
        )
        steps: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
        print("minimal's steps in process, best of 15 (µs per call or per record):")
        for name, us in steps.items():
            print(f"  {name:<44} {us:>7.3f}")
    if args.json:
        print(json.dumps(results))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
