"""CPU time of a process and of its child processes, read from /proc (Linux).

utime + stime over all threads, in seconds. The benches read it at the start and end of a
measured window: CPU per unit of work is stable on a noisy machine where latency is not.

`thread_sched_s`: for one thread of this process, its time on a CPU and its time runnable but
waiting for one (the kernel's schedstat). The second is what a box shared with other work
costs a thread in latency, and no CPU counter shows it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """utime + stime of `pid` (all its threads), seconds; 0.0 once it has gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0.0
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "
    return (int(fields[11]) + int(fields[12])) * _TICK_S


def thread_sched_s(native_id: int) -> tuple[float, float] | None:
    """(seconds on a CPU, seconds runnable and waiting for a CPU) of this process's thread
    `native_id` (`threading.get_native_id()`), from /proc/self/task/<id>/schedstat; None where
    it cannot be read (not Linux, a kernel without schedstat, the thread gone)."""
    try:
        run_ns, wait_ns = Path(f"/proc/self/task/{native_id}/schedstat").read_text().split()[:2]
        return int(run_ns) * 1e-9, int(wait_ns) * 1e-9
    except (OSError, ValueError):
        return None


def children(pid: int) -> list[int]:
    out: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            out += [int(c) for c in (task / "children").read_text().split()]
    except OSError:
        pass
    return out


@dataclass(frozen=True)
class CpuSample:
    main_s: float
    children_s: float


class ProcessCpu:
    """`sample()` the CPU of `pid` and of its children. A child that exits between two samples
    (a restarted writer) takes its time with it; children are summed as they are found."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self._seen: dict[int, float] = {}

    def sample(self) -> CpuSample:
        for c in children(self.pid):
            self._seen[c] = cpu_s(c) or self._seen.get(c, 0.0)
        return CpuSample(cpu_s(self.pid), sum(self._seen.values()))
