"""The bench's load generator, in its own process: N drones at R Hz against one endpoint.

    python -m supervisor.service.bench_load --connect EP --drones N --rate 50 --duration 5

Commands are spread evenly over each period (drones are not synchronized), poses go at
`--pose-rate`, and a detector heartbeat at 10 Hz. Every reply on `*/cmd_vel_limited` is
timestamped on arrival; latency is arrival minus the command's own stamp (`cmd_stamp_ns` in a
supervisor reply, `stamp_ns` in a relayed command), on this host's clock. Throughput and
latency count the replies that arrived during the measured window (after a warm-up), so an
overloaded server shows up as a throughput below the offered rate and a growing latency, not
as missing data. `host_p99_ms` is the 99th percentile of how late this process itself woke for
its 2 ms send ticks: the host's scheduling noise, which bounds what a p99 here can show.
Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import Counter

import numpy as np
import zenoh

from supervisor.service.process import client_config
from supervisor.wire import keys
from supervisor.zenoh_session import open_session


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--drones", type=int, required=True)
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--pose-rate", type=float, default=10.0)
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--warmup", type=float, default=1.0)
    args = p.parse_args()
    n = args.drones
    ids = [f"b{i}" for i in range(n)]
    got: list[tuple[int, bytes]] = []
    lock = threading.Lock()

    def on_reply(sample: zenoh.Sample) -> None:
        t = time.time_ns()
        payload = sample.payload.to_bytes()
        with lock:
            got.append((t, payload))

    with open_session(client_config(args.connect)) as s:
        cmd_pubs = [s.declare_publisher(keys.cmd_vel(d)) for d in ids]
        pose_pubs = [s.declare_publisher(keys.pose(d)) for d in ids]
        det = s.declare_publisher(keys.detections("bench-cam"))
        # direct callback: stamped on zenoh's receive thread, no extra thread hop in the measure
        sub = s.declare_subscriber(
            keys.ALL_LIMITED, zenoh.handlers.Callback(on_reply, indirect=False)
        )
        time.sleep(0.5)
        tick_s = 0.002
        per_period = round(1.0 / args.rate / tick_s)  # ticks per command period
        pose_every = max(1, round(args.rate / args.pose_rate))
        t_start = time.monotonic()
        t_measure = t_start + args.warmup
        wall_measure_ns = time.time_ns() + int(args.warmup * 1e9)
        t_end = t_measure + args.duration
        sent = 0
        sent_measured = 0
        k = 0
        period = 0
        late = 0
        lateness_s: list[float] = []  # how late this process woke for each measured tick
        while True:
            t_tick = t_start + k * tick_s
            now_m = time.monotonic()
            if now_m >= t_end:
                break
            if t_tick > now_m:
                time.sleep(t_tick - now_m)
            elif now_m - t_tick > 0.02:
                late += 1
            if t_tick >= t_measure:
                lateness_s.append(time.monotonic() - t_tick)
            slot = k % per_period
            if slot == 0:
                period += 1
                if period % max(1, int(args.rate // 10)) == 0:
                    det.put(
                        json.dumps(
                            {
                                "stamp_ns": time.time_ns(),
                                "persons": [{"id": "p1", "position_m": [0.0, 0.0, 0.0]}],
                            }
                        )
                    )
            lo, hi = slot * n // per_period, (slot + 1) * n // per_period
            measuring = t_tick >= t_measure
            for i in range(lo, hi):
                stamp = time.time_ns()
                if period % pose_every == 0:
                    pose_pubs[i].put(
                        b'{"stamp_ns":%d,"position_m":[%d.0,5.0,1.3],"orientation_wxyz":[1,0,0,0],'
                        b'"velocity_mps":[0,0,0]}' % (stamp, i % 50)
                    )
                cmd_pubs[i].put(b'{"stamp_ns":%d,"velocity_mps":[1.0,0.5,0.0]}' % stamp)
                sent += 1
                sent_measured += measuring
            k += 1
        time.sleep(0.3)
        sub.undeclare()
    window = (wall_measure_ns, wall_measure_ns + int(args.duration * 1e9))
    lat = []
    bindings: Counter[str] = Counter()
    stale = 0
    for t, payload in got:
        msg = json.loads(payload)
        stamp = msg.get("cmd_stamp_ns", msg.get("stamp_ns"))
        bindings[msg.get("binding", "relayed")] += 1
        if not window[0] <= t < window[1]:  # only replies that arrived in the measured window
            continue
        if msg.get("binding", "") in ("pose_stale", "command_stale"):
            stale += 1  # a fail-safe hover/zero, not a served command
            continue
        lat.append(t - stamp)
    arr = np.array(lat, dtype=np.float64) * 1e-6
    result = {
        "drones": n,
        "sent_per_s": sent_measured / args.duration,
        "replies": len(lat),
        "received_per_s": len(lat) / args.duration,
        "stale_per_s": stale / args.duration,
        "p50_ms": float(np.percentile(arr, 50)) if len(arr) else float("nan"),
        "p99_ms": float(np.percentile(arr, 99)) if len(arr) else float("nan"),
        "max_ms": float(arr.max()) if len(arr) else float("nan"),
        "sent": sent,
        "late_ticks": late,
        # this process's own scheduling delay: a latency tail below it is not measurable here
        "host_p99_ms": float(np.percentile(lateness_s, 99)) * 1e3 if lateness_s else float("nan"),
        "raw_replies": len(got),
        "bindings": dict(bindings),
    }
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
