"""A load generator written from README.md's wire contract alone: one zenoh session for a fleet.

This file imports nothing but the standard library and zenoh (docs/zenoh-fanout.md, "A
generator that stands for the fleet"). It stands for N drones in one client session, the way
a simulator or a first load test would: JSON poses at 10 Hz and commands at 50 Hz on
`fleetsafe/drone/<prefix><i>/pose` and `.../cmd_vel`, an empty detector frame at 10 Hz on
`fleetsafe/detections/cam-1`, and a callback subscriber on `fleetsafe/drone/*/cmd_vel_limited`
that parses each reply as it comes. `--put` chooses how it publishes:

- `pub`: a declared publisher per key (zenoh's idiom for a key put at rate);
- `pub+in`: the same, and every `cmd_vel_limited` key it receives declared with
  `Session.declare_keyexpr`;
- `str`: `Session.put` with the key as a string.

Against fleetsafe's bare relay (`python -m supervisor.service.bench_relay --listen EP
--drones N`, whose drones are `b0` … `b<N-1>`, this file's default prefix) or a supervisor
serving those drones:

    python generator_probe.py --connect EP --drones 500 --seconds 10 --put pub

It prints one JSON line: commands sent in the window (after `--warm-s`, 2 s), the replies to them
by binding (a hover counted only while the generator still sent), the answered fraction (served
replies over commands sent: a relayed command counts as served), the replies' p50/p99 latency
(arrival minus the command's stamp, one host clock), and this process's CPU per second.
Figures only; no test asserts them.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable

import zenoh

HOVERS = ("pose_stale", "pose_invalid", "command_stale", "command_invalid", "input_nonfinite")
TICK_S = 0.002


def main() -> int:
    try:
        return _run()
    except zenoh.ZError as exc:  # a bad or unreachable --connect: one line, no traceback
        print(f"generator_probe: zenoh refused: {exc}", file=sys.stderr)
        return 2


def _run() -> int:
    p = argparse.ArgumentParser(prog="generator_probe.py")
    p.add_argument("--connect", required=True)
    p.add_argument("--drones", type=int, default=500)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--put", choices=("pub", "pub+in", "str"), default="pub")
    p.add_argument("--prefix", default="b", help="drone ids: PREFIX0 … PREFIX<N-1>")
    p.add_argument("--warm-s", type=float, default=2.0, help="load before the window opens")
    args = p.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    ids = [f"{args.prefix}{i}" for i in range(args.drones)]
    replies: list[tuple[int, int, str]] = []  # (command stamp, arrival, binding), ns
    lock = threading.Lock()

    def on_reply(sample: zenoh.Sample) -> None:
        now = time.time_ns()
        m = json.loads(sample.payload.to_bytes())
        stamp = m.get("cmd_stamp_ns", m.get("stamp_ns", 0))  # a reply, or a relayed command
        with lock:
            replies.append((stamp, now, m.get("binding", "relayed")))

    with zenoh.open(conf) as s:
        held = []
        if args.put == "pub+in":
            held = [s.declare_keyexpr(f"fleetsafe/drone/{d}/cmd_vel_limited") for d in ids]
        sub = s.declare_subscriber("fleetsafe/drone/*/cmd_vel_limited", on_reply)
        put_pose: list[Callable[[str], object]]
        put_cmd: list[Callable[[str], object]]
        if args.put == "str":
            put_pose = [functools.partial(s.put, f"fleetsafe/drone/{d}/pose") for d in ids]
            put_cmd = [functools.partial(s.put, f"fleetsafe/drone/{d}/cmd_vel") for d in ids]
        else:
            put_pose = [s.declare_publisher(f"fleetsafe/drone/{d}/pose").put for d in ids]
            put_cmd = [s.declare_publisher(f"fleetsafe/drone/{d}/cmd_vel").put for d in ids]
        time.sleep(min(1.0, args.warm_s))  # the declarations on their way
        t0, tick, sent, window_start, start_ns = time.monotonic(), 0, 0, 0.0, 0
        cpu0 = os.times()
        while (elapsed := time.monotonic() - t0) < args.warm_s + args.seconds:
            if not window_start and elapsed >= args.warm_s:
                window_start, start_ns, sent, cpu0 = time.monotonic(), time.time_ns(), 0, os.times()
            tick += 1
            now_ns = time.time_ns()
            for i in range(tick % 10, len(ids), 10):  # every drone each 10 ticks: 50 Hz
                if (tick // 10) % 5 == i % 5:  # and a pose every fifth time: 10 Hz
                    xyz = [i % 40 * 0.5, i // 40 * 0.5, 1.5]
                    q, v = [1, 0, 0, 0], [0, 0, 0]
                    pose = {"stamp_ns": now_ns, "position_m": xyz, "orientation_wxyz": q,
                            "velocity_mps": v}  # fmt: skip
                    put_pose[i](json.dumps(pose))
                put_cmd[i](json.dumps({"stamp_ns": now_ns, "velocity_mps": [0.5, 0.1, 0.0]}))
                sent += 1
            if tick % 50 == 0:
                frame = {"stamp_ns": now_ns, "persons": []}
                s.put("fleetsafe/detections/cam-1", json.dumps(frame))
            if (wait := t0 + tick * TICK_S - time.monotonic()) > 0:
                time.sleep(wait)
        window_s, end_ns = time.monotonic() - window_start, time.time_ns()
        cpu1 = os.times()
        time.sleep(0.3)  # replies still on their way to commands of the window
        with lock:  # the replies to commands stamped in the window; hovers only while it sent
            # (once it stops, every drone's pose goes stale: the watchdog's hovers then are
            # the right answer to a fleet gone silent, not to the load)
            mine = [
                (a - c, b)
                for c, a, b in replies
                if start_ns <= c < end_ns and (a < end_ns or b not in HOVERS)
            ]
        bindings = dict(Counter(b for _, b in mine))
        lat = sorted(d / 1e6 for d, _ in mine)
        sub.undeclare()
        for k in held:
            s.undeclare(k)
    served = sum(v for k, v in bindings.items() if k not in HOVERS)
    cpu_s = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    print(json.dumps({
        "drones": args.drones, "put": args.put, "sent": sent, "window_s": round(window_s, 2),
        "bindings": bindings, "answered": round(served / max(sent, 1), 4),
        "p50_ms": lat[len(lat) // 2] if lat else None,
        "p99_ms": lat[int(len(lat) * 0.99)] if lat else None,
        "cpu_per_s": round(cpu_s / max(window_s, 1e-9), 3),
    }))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
