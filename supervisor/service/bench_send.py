"""The bench's sender, in its own process: N drones' commands, poses and a detector heartbeat.

    python -m supervisor.service.bench_send --connect EP --drones N

Prints "ready" once its session is open, then reads one line on stdin, "T S W": starting at
wall time T (ns), for S seconds, counting sends from wall time W (ns) on: commands at
`--rate` per drone (spread evenly over each period, drones not synchronized), poses at
`--pose-rate`, a 10 Hz detector heartbeat with one person. Every payload carries its own
wall-clock stamp; the receiver (bench_recv, another process) measures arrival minus that
stamp. Puts use string keys (`Session.put`), the way a fleet of separate drones would publish.
Prints one JSON line: what was sent, and `host_p99_ms` and `host_max_ms`, how late this
process itself woke for its 2 ms ticks (the host's scheduling noise, a floor under any latency
measured here; the longest, a stall in which no pose or command was sent).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from supervisor.service.process import client_config
from supervisor.wire import keys
from supervisor.zenoh_session import open_session

TICK_S = 0.002


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--drones", type=int, required=True)
    p.add_argument("--id-prefix", default="b")
    p.add_argument("--rate", type=float, default=50.0, help="commands per drone per second")
    p.add_argument("--pose-rate", type=float, default=10.0, help="poses per drone per second")
    args = p.parse_args()
    n = args.drones
    ids = [f"{args.id_prefix}{i}" for i in range(n)]
    cmd_keys = [keys.cmd_vel(d) for d in ids]
    pose_keys = [keys.pose(d) for d in ids]
    det_key = keys.detections("bench-cam")
    per_period = max(1, round(1.0 / args.rate / TICK_S))  # ticks per command period
    pose_every = max(1, round(args.rate / args.pose_rate))
    sent = sent_poses = sent_in_window = late = 0
    lateness_s: list[float] = []
    with open_session(client_config(args.connect)) as s:
        put = s.put
        print("ready", flush=True)
        start_ns, seconds, window_start_ns = sys.stdin.readline().split()
        args.start_ns, args.seconds = int(start_ns), float(seconds)
        args.window_start_ns = int(window_start_ns)
        delay = (args.start_ns - time.time_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        t_start = time.monotonic()
        cpu0 = time.process_time()
        t_end = t_start + args.seconds
        k = period = 0
        while True:
            t_tick = t_start + k * TICK_S
            now_m = time.monotonic()
            if now_m >= t_end:
                break
            if t_tick > now_m:
                time.sleep(t_tick - now_m)
            elif now_m - t_tick > 0.02:
                late += 1
            lateness_s.append(time.monotonic() - t_tick)
            slot = k % per_period
            if slot == 0:
                period += 1
                if period % max(1, int(args.rate // 10)) == 0:
                    put(
                        det_key,
                        b'{"stamp_ns":%d,"persons":[{"id":"p1","position_m":[0.0,0.0,0.0]}]}'
                        % time.time_ns(),
                    )
            lo, hi = slot * n // per_period, (slot + 1) * n // per_period
            poses = period % pose_every == 0
            for i in range(lo, hi):
                stamp = time.time_ns()
                if poses:
                    put(
                        pose_keys[i],
                        b'{"stamp_ns":%d,"position_m":[%d.0,5.0,1.3],"orientation_wxyz":[1,0,0,0],'
                        b'"velocity_mps":[0,0,0]}' % (stamp, i % 50),
                    )
                    sent_poses += 1
                put(cmd_keys[i], b'{"stamp_ns":%d,"velocity_mps":[1.0,0.5,0.0]}' % stamp)
                sent += 1
                sent_in_window += stamp >= args.window_start_ns
            k += 1
        cpu_s = time.process_time() - cpu0
    late_ms = np.array(lateness_s) * 1e3
    print(
        json.dumps(
            {
                "sent": sent,
                "sent_poses": sent_poses,
                "sent_in_window": sent_in_window,
                "late_ticks": late,
                "cpu_per_s": cpu_s / args.seconds,  # cores this process used while sending
                "host_p99_ms": float(np.percentile(late_ms, 99)) if len(late_ms) else 0.0,
                # its longest stall: a drone whose pose fell due in it may be decided with a
                # pose over 0.2 s old (a `pose_stale` hover the supervisor did not cause)
                "host_max_ms": float(late_ms.max()) if len(late_ms) else 0.0,
            }
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
