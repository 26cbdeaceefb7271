"""The three processes of `fleetsafe bench fanout`: sender, relay and receiver, plain zenoh.

This file imports nothing but the standard library and zenoh, and `bench_fanout` runs it by
its path (`python fanout_probe.py ROLE ...`), not as a module of the package, so the measuring
processes load nothing of fleetsafe. It can be copied out alone to reproduce the effect
elsewhere (docs/zenoh-fanout.md):

    python fanout_probe.py relay --listen tcp/127.0.0.1:7450 --keys 1000 --mode pub
    python fanout_probe.py recv --connect tcp/127.0.0.1:7450
    python fanout_probe.py send --connect tcp/127.0.0.1:7450 --drones 1000 --rate 50 --seconds 7

- send: DRONES x RATE Hz small messages (a 19-digit `time_ns` stamp, then a JSON command) on
  `bench/d<i>/cmd` for i < --inbound-keys (1 by default), spread over 2 ms ticks.
- relay: subscribes `bench/*/cmd` (FIFO channel drained by its main thread) and republishes each
  message on one of KEYS keys `bench/d<i>/out`, round robin. --mode: `pub` through declared
  publishers, `str` through `Session.put` with the key as a string, `ke` through `Session.put`
  with declared key expressions. --declare-inbound additionally declares the key expressions the
  sender uses (`Session.declare_keyexpr`), which gives them a resource with a route cache in the
  relay's routing tables.
- recv: subscribes `bench/*/out` (or, with --per-key N, one subscriber per key `bench/d<i>/out`,
  as per-drone clients would) and counts arrivals and their latency (arrival - the sender's
  stamp).

relay and recv print `ready` once declared and a JSON line of figures when they get SIGTERM
(or SIGINT); send prints its JSON line when done.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from typing import Any

import zenoh

INBOUND = "bench/d{i}/cmd"
OUTBOUND = "bench/d{i}/out"
PAYLOAD = b'{"velocity_mps":[1.0,0.5,0.0]}'


def _session(args: argparse.Namespace) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(args.zmode))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps([args.listen]))
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _stop_on_signal() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def _thread_cpu_s() -> dict[str, float]:
    """CPU seconds (user + system) of each thread of this process, by `name:tid` (Linux)."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except OSError:
            continue
        out[f"{name}:{tid}"] = (int(fields[11]) + int(fields[12])) / tick
    return out


def _busiest(before: dict[str, float], after: dict[str, float]) -> tuple[str, float]:
    deltas = {k: v - before.get(k, 0.0) for k, v in after.items()}
    if not deltas:
        return ("?", float("nan"))
    name = max(deltas, key=lambda k: deltas[k])
    return (name.split(":")[0], round(deltas[name], 2))


def relay(args: argparse.Namespace) -> dict[str, Any]:
    stop = _stop_on_signal()
    with _session(args) as s:
        keys = [OUTBOUND.format(i=i) for i in range(args.keys)]
        declared_in = [
            s.declare_keyexpr(INBOUND.format(i=i))
            for i in range(args.inbound_keys if args.declare_inbound else 0)
        ]
        if args.mode == "pub":
            pubs = [s.declare_publisher(k) for k in keys]

            def out(i: int, payload: bytes) -> None:
                pubs[i].put(payload)
        elif args.mode == "ke":
            kes = [s.declare_keyexpr(k) for k in keys]

            def out(i: int, payload: bytes) -> None:
                s.put(kes[i], payload)
        else:

            def out(i: int, payload: bytes) -> None:
                s.put(keys[i], payload)

        sub = s.declare_subscriber("bench/*/cmd", zenoh.handlers.FifoChannel(1 << 19))
        print("ready", flush=True)
        cpu0, threads0 = time.process_time(), _thread_cpu_s()
        n, t_first, t_last = 0, 0.0, 0.0
        while not stop.is_set():
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.0005)
                continue
            out(n % args.keys, sample.payload.to_bytes())
            n += 1
            t_last = time.monotonic()
            t_first = t_first or t_last
        cpu_s = time.process_time() - cpu0
        busiest = _busiest(threads0, _thread_cpu_s())
        del declared_in
    busy_s = t_last - t_first if n > 1 else float("nan")
    return {
        "relayed": n,
        "relayed_per_s": n / busy_s if busy_s > 0 else float("nan"),
        "cpu_s": round(cpu_s, 3),
        "busiest_thread": busiest[0],
        "busiest_thread_cpu_s": busiest[1],
    }


def recv(args: argparse.Namespace) -> dict[str, Any]:
    stop = _stop_on_signal()
    lat_ns: list[int] = []

    def on_sample(sample: zenoh.Sample) -> None:
        lat_ns.append(time.time_ns() - int(sample.payload.to_bytes()[:19]))

    with _session(args) as s:
        if args.per_key:
            # A plain Python callable gets a Python thread of its own per subscriber in
            # zenoh-python (src/handlers.rs, python_callback); 1,000 of them fight for the GIL
            # and the receiver, not the relay, becomes the limit. indirect=False runs the
            # callback on zenoh's receive thread instead.
            direct = zenoh.handlers.Callback(on_sample, None, indirect=False)
            subs = [s.declare_subscriber(OUTBOUND.format(i=i), direct) for i in range(args.per_key)]
        else:
            subs = [s.declare_subscriber("bench/*/out", on_sample)]
        print("ready", flush=True)
        while not stop.wait(0.2):  # a timeout: a signal may land on one of zenoh's threads
            pass
        got = list(lat_ns)
        del subs
    tail = sorted(got[len(got) // 4 :])  # the last three quarters: past the start-up transient

    def pct(p: float) -> float | None:
        return round(tail[min(len(tail) - 1, int(p / 100 * len(tail)))] * 1e-6, 1) if tail else None

    return {"received": len(got), "p50_ms": pct(50), "p99_ms": pct(99)}


def send(args: argparse.Namespace) -> dict[str, Any]:
    with _session(args) as s:
        pubs = [s.declare_publisher(INBOUND.format(i=i)) for i in range(args.inbound_keys)]
        time.sleep(1.0)  # let the relay's subscriber reach us
        tick_s = 0.002
        per = max(1, round(1 / args.rate / tick_s))
        k = sent = 0
        t0 = time.monotonic()
        while True:
            now = time.monotonic()
            if now - t0 > args.seconds:
                break
            due = t0 + k * tick_s
            if due > now:
                time.sleep(due - now)
            slot = k % per
            for i in range(slot * args.drones // per, (slot + 1) * args.drones // per):
                pubs[i % args.inbound_keys].put(b"%019d" % time.time_ns() + PAYLOAD)
                sent += 1
            k += 1
        time.sleep(0.2)
    return {"sent": sent, "sent_per_s": round(sent / args.seconds)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("role", choices=("send", "relay", "recv"))
    p.add_argument("--listen", default="")
    p.add_argument("--connect", default="")
    p.add_argument("--zmode", default="peer", choices=("peer", "client"))
    p.add_argument("--keys", type=int, default=1000, help="relay: outbound keys")
    p.add_argument("--mode", default="pub", choices=("pub", "str", "ke"), help="relay: how it puts")
    p.add_argument("--declare-inbound", action="store_true", help="relay: declare inbound keys")
    p.add_argument("--inbound-keys", type=int, default=1, help="send/relay: inbound keys")
    p.add_argument("--per-key", type=int, default=0, help="recv: N per-key subscribers")
    p.add_argument("--drones", type=int, default=1000, help="send: messages per period")
    p.add_argument("--rate", type=float, default=50.0, help="send: Hz per drone")
    p.add_argument("--seconds", type=float, default=7.0, help="send: how long")
    args = p.parse_args(argv)
    result = {"send": send, "relay": relay, "recv": recv}[args.role](args)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
