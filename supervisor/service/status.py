"""The status queryable's reply: what the supervisor serves, and how it is doing."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from supervisor.core.state import NEVER
from supervisor.service import proc_cpu
from supervisor.wire import keys

if TYPE_CHECKING:
    from supervisor.service.supervisor import Supervisor


# An iteration this long leaves every input older by as much: at the default 0.2 s timeouts, a
# few such iterations in a row make drones hover (status shows how many there were)
SLOW_ITERATION_NS = 50_000_000


@dataclass
class LoopStats:
    iterations: int = 0
    ticks: int = 0
    direct: int = 0  # iterations run by the direct lane (on the receive thread)
    errors: int = 0
    inputs: int = 0
    commands_served: int = 0
    max_batch: int = 0
    decide_ns_total: int = 0
    publish_ns_total: int = 0
    max_iteration_ns: int = 0  # the longest iteration, ingest to published (wall clock)
    # wall time spent taking inputs from the rings and in iterations (`Supervisor._run`): a
    # counter whose rate is the decision loop's busy fraction, how near its capacity it runs
    busy_ns_total: int = 0
    slow_iterations: int = 0  # iterations longer than SLOW_ITERATION_NS

    def record(
        self, n_inputs: int, n_served: int, decide_ns: int, publish_ns: int, total_ns: int = 0
    ) -> None:
        self.iterations += 1
        self.max_iteration_ns = max(self.max_iteration_ns, total_ns)
        self.busy_ns_total += total_ns
        self.slow_iterations += total_ns > SLOW_ITERATION_NS
        self.inputs += n_inputs
        self.commands_served += n_served
        self.max_batch = max(self.max_batch, n_served)
        self.decide_ns_total += decide_ns
        self.publish_ns_total += publish_ns


_RING_KINDS = (
    ("pose", keys.ALL_POSES),
    ("cmd_vel", keys.ALL_COMMANDS),
    ("detections", keys.ALL_DETECTIONS),
)  # the supervisor's ring subscriptions (Supervisor.connect)


def cpu_counters(recording: dict[str, object]) -> dict[str, object]:
    """CPU seconds so far, counters like `loop.busy_s`: between two reads, their change over
    the change of `loop.commands_served` is the CPU per served command, and over the change of
    `uptime_s` the cores used. `process_s`: this process, every thread (user + system).
    `writer_s`: the recorder's writer process, read from /proc (Linux; 0 elsewhere), plus the
    writers that exited before it (this process's waited-for children); 0 with a writer thread,
    whose time is in `process_s`."""
    t = os.times()
    pid = recording.get("writer_pid")
    writer_s = proc_cpu.cpu_s(pid) if isinstance(pid, int) else 0.0
    return {
        "process_s": t.user + t.system,
        "writer_s": writer_s + t.children_user + t.children_system,
        "cores": os.cpu_count(),
    }


def loop_thread_counters(native_id: int | None) -> dict[str, float | None]:
    """The decision loop thread's time on a CPU and its time runnable but waiting for one, in
    seconds since it started (counters like `busy_s`; None where unknown: not Linux, or the
    loop not running). Both count the loop's idle looks at the rings too, which `busy_s` does
    not. Over a window, a large share waiting for a CPU says the box's other work is taking the
    supervisor's cores, not that the supervisor's work grew (docs/service.md, "The eighth
    round")."""
    got = proc_cpu.thread_sched_s(native_id) if native_id is not None else None
    on_cpu_s, waiting_s = got if got is not None else (None, None)
    return {"thread_on_cpu_s": on_cpu_s, "thread_waiting_for_cpu_s": waiting_s}


def status_json(sup: Supervisor) -> bytes:
    s = sup.stats
    now = sup.clock.now_ns()
    it = max(s.iterations, 1)
    ages = [(now - int(t)) * 1e-6 for t in sup.fleet.pose_stamp_ns if t != NEVER]
    ages.sort()
    # inputs the rings' drain superseded (newest per key) never reach the inbox: counted here
    ring = sup.transport.superseded
    received = dict(sup.inbox.received)
    for kind, key_expr in _RING_KINDS:
        received[kind] += ring.get(key_expr, 0)
    recording = sup.sink.health()
    body = {
        "supervisor_id": sup.config.supervisor_id,
        "uptime_s": (now - sup.started_ns) * 1e-9,
        "drones": len(sup.fleet),
        "sources": [src.id for src in sup.detections.sources],
        "policy": sup.loaded.model.policy.id,
        "airframes": list(sup.loaded.model.airframe_ids),
        "profile_sha256": sup.loaded.hashes,
        "watchdog_hz": sup.config.watchdog_hz,
        "received": received,
        "accepted": dict(sup.ingest.accepted),
        "rejected": sup.rejections.summary(),
        "published": {
            "cmd_vel_limited": sup.outputs.published_limited,
            "caps": sup.outputs.published_caps,
            # outputs that raised, per drone (the others were still published)
            "failed": dict(sup.outputs.failed),
        },
        "recording": recording,
        # what serving costs in CPU: per served command and in cores, from two reads
        "cpu": cpu_counters(recording),
        # drones whose last limited command was a fail-safe hover or zero, and why
        "hovering": sup.outputs.hovering(),
        "stops": sup.stops.status(),
        # the garbage collector's pauses while the loop ran: a long one stalls every thread
        "gc": sup.gc_pauses.status(),
        "pose_age_ms": {
            "median": ages[len(ages) // 2] if ages else None,
            "max": ages[-1] if ages else None,
        },
        "loop": {
            "iterations": s.iterations,
            "ticks": s.ticks,
            "direct": s.direct,
            "errors": s.errors,
            "input_errors": sup.ingest.errors,
            "commands_served": s.commands_served,
            "max_commands_per_decide": s.max_batch,
            "mean_decide_ms": s.decide_ns_total / it * 1e-6,
            "mean_publish_ms": s.publish_ns_total / it * 1e-6,
            "max_iteration_ms": s.max_iteration_ns * 1e-6,
            "iterations_over_50_ms": s.slow_iterations,
            # a counter: busy_s over uptime_s between two reads is the loop's busy fraction
            "busy_s": s.busy_ns_total * 1e-9,
            # the loop thread's time on a CPU and waiting for one (counters, Linux)
            **loop_thread_counters(sup.loop_native_id),
            "inbox_backlog": len(sup.inbox),
            # superseded by a newer input on the same key before decoding: in the rings'
            # drain (transport) or waiting in the inbox
            "inbox_superseded": sup.inbox.superseded + sum(ring.values()),
            "inbox_dropped": sup.inbox.dropped,
        },
    }
    return json.dumps(body, separators=(",", ":")).encode()
