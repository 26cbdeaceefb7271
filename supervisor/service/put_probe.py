"""What one put costs the thread that publishes it: plain zenoh, in the shape of a reply burst.

This file imports nothing but the standard library and zenoh, and is run by its path, so it
can be copied out alone (docs/service.md, "The ninth round"):

    python supervisor/service/put_probe.py --variant pub+sub+load [--seconds 5]

A peer (this process) listens on a free loopback port with one declared publisher per key
`bench/d<i>/cmd_vel_limited` (500 keys) and puts a burst of 250 small JSON replies every 10
ms (25,000 a second, what 500 drones at 50 Hz are answered with), timing only the puts with
`time.thread_time_ns()`. `--variant` joins with `+`:

- `pub`: declared publishers (the default); `ke`: `Session.put` with declared key
  expressions; `str`: `Session.put` with string keys;
- `sub`: a client process subscribed to `bench/*/cmd_vel_limited` (the replies leave the
  process, as they do for a fleet);
- `load`: a client process sending 25,000 commands a second on `bench/d<i>/cmd_vel`, which
  this process takes from a `RingChannel` between bursts, as the supervisor's loop does;
- `work`: about 2 µs of Python between two puts, as a loop encoding each reply does (then the
  figure is the burst's CPU, the work included; `workonly` is the same without the puts);
- `express`, `drop`, `block`: publisher options.

It prints one line: CPU per put, the puts timed, the thread's CPU, the inputs taken.
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing as mp
import socket
import time
from collections.abc import Callable
from typing import Any

import zenoh

DRONES = 500
BURST = 250
BURST_EVERY_S = 0.01
REPLY = (
    b'{"binding":"platform","cap_mps":2.0,"cmd_stamp_ns":1765000000000000000,"drone_id":"b1",'
    b'"reason":"platform max 2.00 m/s","seq":12345,"stamp_ns":1765000000000000000,'
    b'"supervisor_id":"bench","velocity_mps":[0.1,0.2,0.3],"yaw_rate_rps":0.0}'
)


def _config(mode: str, listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        c.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps([connect]))
    return c


def _subscriber(endpoint: str, ready: Any, stop: Any) -> None:
    with zenoh.open(_config("client", connect=endpoint)) as s:
        s.declare_subscriber("bench/*/cmd_vel_limited", lambda sample: None)
        ready.set()
        stop.wait()


def _load(endpoint: str, ready: Any, stop: Any) -> None:
    with zenoh.open(_config("client", connect=endpoint)) as s:
        ready.set()
        payload = b'{"stamp_ns":1,"velocity_mps":[0.1,0.2,0.3]}'
        keys = [f"bench/d{i}/cmd_vel" for i in range(DRONES)]
        per_tick = DRONES * 50 // 500  # 50 Hz each, in 2 ms ticks
        t, k = time.perf_counter(), 0
        while not stop.is_set():
            for _ in range(per_tick):
                s.put(keys[k % DRONES], payload)
                k += 1
            t += 0.002
            if (d := t - time.perf_counter()) > 0:
                time.sleep(d)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _puts(s: zenoh.Session, parts: set[str]) -> list[Callable[[bytes], Any]]:
    keys = [f"bench/d{i}/cmd_vel_limited" for i in range(DRONES)]
    if "str" in parts or "ke" in parts:
        targets: list[Any] = keys if "str" in parts else [s.declare_keyexpr(k) for k in keys]
        return [functools.partial(s.put, k) for k in targets]
    options: dict[str, Any] = {}
    if "express" in parts:
        options["express"] = True
    for name in ("drop", "block"):
        if name in parts:
            options["congestion_control"] = getattr(zenoh.CongestionControl, name.upper())
    return [s.declare_publisher(k, **options).put for k in keys]


PARTS = ("pub", "ke", "str", "sub", "load", "work", "workonly", "express", "drop", "block")


def run(variant: str, seconds: float) -> str:
    parts = set(variant.split("+"))
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    ctx = mp.get_context("spawn")  # never fork a process holding a zenoh session
    stop = ctx.Event()
    procs = []
    with zenoh.open(_config("peer", listen=endpoint)) as s:
        ring = None
        if "load" in parts:
            ring = s.declare_subscriber("bench/*/cmd_vel", zenoh.handlers.RingChannel(16384))
        for role, wanted in ((_subscriber, "sub"), (_load, "load")):
            if wanted in parts:
                ready = ctx.Event()
                proc = ctx.Process(target=role, args=(endpoint, ready, stop))
                proc.start()
                ready.wait(30.0)
                procs.append(proc)
        puts = _puts(s, parts)
        time.sleep(1.0)  # routes and the load settle
        timed_ns = n = taken = j = 0
        thread0 = time.thread_time_ns()
        work, only = "work" in parts or "workonly" in parts, "workonly" in parts
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            while ring is not None and ring.try_recv() is not None:
                taken += 1
            t0 = time.thread_time_ns()
            for _ in range(BURST):
                if work:
                    x = 0
                    for q in range(40):
                        x += q
                if not only:
                    puts[j % DRONES](REPLY)
                j += 1
            timed_ns += time.thread_time_ns() - t0
            n += BURST
            time.sleep(BURST_EVERY_S)
        thread_ms = (time.thread_time_ns() - thread0) / 1e6
        stop.set()
        for proc in procs:
            proc.join(10.0)
    return (
        f"{variant}: {timed_ns / n:.0f} ns of CPU per put over {n} puts; this thread "
        f"{thread_ms:.0f} ms of CPU; {taken} inputs taken"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--variant", default="pub+sub+load")
    p.add_argument("--seconds", type=float, default=5.0)
    args = p.parse_args()
    unknown = sorted(set(args.variant.split("+")) - set(PARTS))
    if unknown:
        p.error(f"--variant {args.variant!r}: {', '.join(unknown)} not one of {', '.join(PARTS)}")
    if not 0.1 <= args.seconds <= 600.0:
        p.error(f"--seconds {args.seconds:g}: must be in [0.1, 600]")
    print(run(args.variant, args.seconds), flush=True)


if __name__ == "__main__":
    main()
