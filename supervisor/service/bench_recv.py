"""The bench's receiver, in its own process: every limited command, stamped on arrival.

    python -m supervisor.service.bench_recv --connect EP

Prints "ready" once subscribed, then reads one line on stdin, "A B U": the window [A, B) and
the wall time U to stop listening (ns).

Subscribes `fleetsafe/drone/*/cmd_vel_limited` and keeps (arrival, payload) per reply; the
callback only appends, parsing happens after the window, so this process measures rather than
competes. Latency is arrival minus the command's own stamp (`cmd_stamp_ns` in a supervisor
reply, `stamp_ns` in a relayed command), on the host clock the sender stamped with. Counted
in the window [A, B): served commands, fail-safe hovers (`pose_stale`, `command_stale`,
`pose_invalid`, `command_invalid`, `input_nonfinite` bindings) by reason, and per drone,
which drones were served and which hovered, and the longest stretch of the window in which
no drone was served (`fleet_served_gap_ms`: a whole-fleet hover shows there). Prints "ready"
once subscribed, then one JSON line after U.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import sys
import time
from collections import Counter

import numpy as np
import zenoh

from supervisor.service.process import client_config
from supervisor.wire import keys
from supervisor.zenoh_session import open_session

HOVERS = ("pose_stale", "command_stale", "pose_invalid", "command_invalid", "input_nonfinite")


def summarize(
    got: list[tuple[int, str, bytes]], window: tuple[int, int], seconds: float
) -> dict[str, object]:
    lat: list[int] = []
    hovers: Counter[str] = Counter()
    served_by: Counter[str] = Counter()
    hovered_by: Counter[str] = Counter()
    bindings: Counter[str] = Counter()
    served_at: list[int] = []
    for t, key, payload in got:
        if not window[0] <= t < window[1]:
            continue
        msg = json.loads(payload)
        drone = keys.drone_id_of(key) or "?"
        binding = msg.get("binding", "relayed")
        bindings[binding] += 1
        if binding in HOVERS:
            hovers[binding] += 1
            hovered_by[drone] += 1
            continue
        served_by[drone] += 1
        served_at.append(t)
        lat.append(t - msg.get("cmd_stamp_ns", msg.get("stamp_ns", t)))
    arr = np.array(lat, dtype=np.float64) * 1e-6
    drones = set(served_by) | set(hovered_by)
    # the longest stretch of the window with no served reply to any drone: a whole-fleet hover
    # (or silence) shows here however short the rest of the run makes it look
    edges = [window[0], *sorted(served_at), window[1]]
    fleet_gap_ms = max(b - a for a, b in itertools.pairwise(edges)) * 1e-6
    only_hover = sorted(d for d in drones if served_by[d] == 0)
    # served replies per whole second of the window: a long run's loss as a steady shortfall
    # or as dips (a stall) shows here where the run's total cannot tell them apart
    n_s = max(int((window[1] - window[0]) // 1_000_000_000), 1)
    per_second = np.bincount(
        (np.array(served_at, dtype=np.int64) - window[0]) // 1_000_000_000, minlength=n_s
    )[:n_s].tolist()
    return {
        "served": len(lat),
        "served_per_s": len(lat) / seconds,
        "hovers": sum(hovers.values()),
        "hovers_by_reason": dict(hovers),
        "bindings": dict(bindings),
        "p50_ms": float(np.percentile(arr, 50)) if len(arr) else float("nan"),
        "p99_ms": float(np.percentile(arr, 99)) if len(arr) else float("nan"),
        "max_ms": float(arr.max()) if len(arr) else float("nan"),
        "drones_heard": len(drones),
        "drones_served": sum(1 for d in drones if served_by[d] > 0),
        "drones_only_hovering": only_hover[:20],
        "drones_only_hovering_count": len(only_hover),
        "drones_with_hovers": len(hovered_by),
        "fleet_served_gap_ms": fleet_gap_ms,
        "served_each_s": per_second,
    }


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    args = p.parse_args()
    got: list[tuple[int, zenoh.Sample]] = []
    append = got.append
    now = time.time_ns

    def on_reply(sample: zenoh.Sample) -> None:  # the least work per sample: parsed later
        append((now(), sample))

    # Every reply is kept until the window ends (25,000 a second at 500 drones): the garbage
    # collector's full passes over them stalled this process's receive thread for longer and
    # longer as a run went on, so zenoh queued and dropped replies to it, and a 60 s run read as
    # a slower relay and supervisor than a 10 s one (18 Dec: relay p99 262 ms, supervisor 74 %
    # answered, against 4 ms and 99 % over 10 s). Nothing here makes reference cycles.
    gc.disable()
    with open_session(client_config(args.connect)) as s:
        sub = s.declare_subscriber(
            keys.ALL_LIMITED, zenoh.handlers.Callback(on_reply, indirect=False)
        )
        print("ready", flush=True)
        w0, w1, until = (int(x) for x in sys.stdin.readline().split())
        cpu0 = time.process_time()
        delay = (until - time.time_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        cpu_s = time.process_time() - cpu0
        sub.undeclare()
        replies = [(t, str(s.key_expr), s.payload.to_bytes()) for t, s in got]
    out = summarize(replies, (w0, w1), (w1 - w0) / 1e9)
    out["raw_replies"] = len(replies)
    out["cpu_per_s"] = cpu_s / max((until - w0) / 1e9, 1e-9)  # cores used while receiving
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
