"""What a supervisor's status says about its load: rates between two reads, or since its start.

The status reply (`status.status_json`) holds counters: commands served, the loop's busy wall
time, CPU seconds of the process and of its writer, records dropped, inputs refused, inputs
received and superseded. One read
gives their averages since the supervisor started (start-up included); two reads of the same
supervisor give their rates over the time between them, which is what an operator plans with.
`load(after, before)` computes either. It is pure: the console (`status_console`) does the
asking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

SHOWN = 10  # hovering drones named in `describe`


@dataclass(frozen=True)
class Load:
    supervisor_id: str
    window_s: float  # the time between the two reads, or the uptime for one
    since_start: bool  # one read: averages since the supervisor started
    drones: int
    served_per_s: float
    busy_fraction: float  # the decision loop's busy wall time over the window
    process_us_per_cmd: float  # CPU per served command: the supervisor process
    writer_us_per_cmd: float  # and its recorder's writer process
    cores: float  # CPU cores in use, process and writer together
    cores_available: int | None
    hovering: int  # drones whose last limited command was a hover or zero, now
    hovering_by_reason: dict[str, int]
    hovering_drones: tuple[str, ...]  # their ids, as many as the status lists (50)
    dropped: int  # records the recorder dropped or lost, in the window
    rejected: int  # inputs refused, in the window
    # inputs replaced in the inbox by a newer one on the same key before the loop took them,
    # in the window: a superseded command is never answered (the freshest is served), so this
    # is what long iterations cost the drones (docs/service.md, "The sixth round")
    superseded: int = 0
    received: int = 0  # inputs received, in the window
    # the loop thread's time on a CPU, and runnable but waiting for one, over the window (NaN
    # where the status has no such counters: not Linux, an older supervisor)
    loop_on_cpu_fraction: float = math.nan
    loop_waiting_fraction: float = math.nan
    # the recorder's error now (a writer that could not restart: its disk refuses writes),
    # and why the last writer was lost; None where there is none
    recording_error: str | None = None
    last_writer_failure: str | None = None
    writer_silent_s: float = 0.0  # since its last flush (it flushes every ~0.5 s)

    @property
    def us_per_cmd(self) -> float:
        return self.process_us_per_cmd + self.writer_us_per_cmd


def _counter(status: dict[str, Any], *path: str) -> float | None:
    """The number at `path`, None where the reply has none there."""
    value: Any = status
    for key in path:
        value = value.get(key) if isinstance(value, dict) else None
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _get(status: dict[str, Any], *path: str) -> float:
    """A counter at `path`, 0.0 where the reply has none (an older supervisor's, or no writer)."""
    value = _counter(status, *path)
    return 0.0 if value is None else value


def _section(status: dict[str, Any], key: str) -> dict[str, Any]:
    """`status[key]` where it is an object, else an empty one."""
    value = status.get(key)
    return value if isinstance(value, dict) else {}


def _per(amount: float, count: float) -> float:
    return amount / count if count > 0 else math.nan


def load(after: dict[str, Any], before: dict[str, Any] | None = None) -> Load:
    """The load shown by `after`, over the time since `before` (the same supervisor's earlier
    reply) or, without it, since the supervisor started. A supervisor restarted between the
    two (its uptime went back) counts from its new start."""
    if before is not None and _get(after, "uptime_s") < _get(before, "uptime_s"):
        before = None
    since_start = before is None
    base: dict[str, Any] = {} if before is None else before

    def delta(*path: str) -> float:
        return _get(after, *path) - _get(base, *path)

    def known_delta(*path: str) -> float:
        """As `delta`, NaN unless `after` (and `before`, if given) has the counter."""
        a, b = _counter(after, *path), 0.0 if before is None else _counter(before, *path)
        return math.nan if a is None or b is None else a - b

    window_s = delta("uptime_s")
    served = delta("loop", "commands_served")
    process_s, writer_s = delta("cpu", "process_s"), delta("cpu", "writer_s")
    hovering = _section(after, "hovering")
    by_reason = _section(hovering, "by_reason")
    listed = hovering.get("drones")
    cores = _section(after, "cpu").get("cores")
    return Load(
        supervisor_id=str(after.get("supervisor_id", "?")),
        window_s=window_s,
        since_start=since_start,
        drones=int(_get(after, "drones")),
        served_per_s=_per(served, window_s),
        busy_fraction=_per(delta("loop", "busy_s"), window_s),
        process_us_per_cmd=1e6 * _per(process_s, served),
        writer_us_per_cmd=1e6 * _per(writer_s, served),
        cores=_per(process_s + writer_s, window_s),
        cores_available=cores if isinstance(cores, int) else None,
        hovering=int(_get(after, "hovering", "count")),
        hovering_by_reason={str(k): int(v) for k, v in by_reason.items()},
        hovering_drones=tuple(map(str, listed)) if isinstance(listed, list) else (),
        dropped=int(delta("recording", "dropped")),
        rejected=int(delta("rejected", "total")),
        superseded=int(delta("loop", "inbox_superseded")),
        received=int(sum(delta("received", k) for k in _section(after, "received"))),
        loop_on_cpu_fraction=_per(known_delta("loop", "thread_on_cpu_s"), window_s),
        loop_waiting_fraction=_per(known_delta("loop", "thread_waiting_for_cpu_s"), window_s),
        recording_error=_text(after, "recording", "error"),
        last_writer_failure=_text(after, "recording", "last_writer_failure"),
        writer_silent_s=_counter(after, "recording", "writer_silent_s") or 0.0,
    )


def _text(status: dict[str, Any], *path: str) -> str | None:
    """The string at `path`, None where the reply has none (or an empty one) there."""
    value: Any = status
    for key in path:
        value = value.get(key) if isinstance(value, dict) else None
    return value if isinstance(value, str) and value else None


def loop_split(on_cpu: float, waiting: float) -> str:
    """The loop thread's split, as `describe` appends it to the busy fraction: for example
    " (on a CPU 66 %, waiting for one 21 %)"; "" where either is unknown."""
    if math.isnan(on_cpu) or math.isnan(waiting):
        return ""
    return f" (on a CPU {100 * on_cpu:.0f} %, waiting for one {100 * waiting:.0f} %)"


WRITER_SILENT_S = 5.0  # a writer that flushes every 0.5 s and has not for this long hangs


def describe(x: Load) -> str:
    """Two lines for a person: what it serves and what that costs."""
    span = f"since start ({x.window_s:.0f} s)" if x.since_start else f"over {x.window_s:.1f} s"
    of = f" of {x.cores_available}" if x.cores_available else ""
    if math.isnan(x.us_per_cmd):
        cost = f"no command served, {x.cores:.2f} cores{of}"
    else:
        split = f"{x.process_us_per_cmd:.1f} supervisor + {x.writer_us_per_cmd:.1f} writer"
        cost = f"{x.us_per_cmd:.1f} µs per served command ({split}), {x.cores:.2f} cores{of}"
    why = ", ".join(f"{k} {n}" for k, n in sorted(x.hovering_by_reason.items()))
    who = ", ".join(x.hovering_drones[:SHOWN])
    if x.hovering > SHOWN:
        who += f" and {x.hovering - SHOWN} more"
    return (
        f"{x.supervisor_id}: {x.drones} drones, {x.served_per_s:,.0f} commands served/s {span}; "
        f"loop busy {100 * x.busy_fraction:.0f} %"
        f"{loop_split(x.loop_on_cpu_fraction, x.loop_waiting_fraction)}; CPU {cost}\n"
        f"  hovering now: {x.hovering}{f' ({why}: {who})' if why else ''}; records dropped "
        f"{x.dropped}; inputs refused {x.rejected}; inputs superseded {x.superseded}"
        f"{f' ({x.superseded / x.received:.1%} of those received)' if x.received > 0 else ''}"
        + (f"\n  recording: {x.recording_error}" if x.recording_error else "")
        + (
            f"\n  recording: the writer has not flushed for {x.writer_silent_s:.0f} s (its "
            "disk may hang; records are dropped and counted)"
            if x.writer_silent_s >= WRITER_SILENT_S and not x.recording_error
            else ""
        )
        + (
            f"\n  last writer lost: {x.last_writer_failure}"
            if x.last_writer_failure and x.last_writer_failure != x.recording_error
            else ""
        )
    )
