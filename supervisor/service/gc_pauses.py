"""The garbage collector's pauses, as the status reports them.

A collection stops every Python thread of the process, the decision loop's included, for as
long as it takes; a long one ages every input by as much, and at the default 0.2 s timeouts a
few such pauses make drones' poses look stale. `GcPauses` times each collection through
`gc.callbacks` (two clock reads per collection; a collection happens every few hundred
allocations of container objects at most) so that an operator, or the bench, can tell a
garbage-collection stall from a loop that is merely behind.
"""

from __future__ import annotations

import gc
import time
from typing import Any

# A pause this long is worth counting apart: a tenth of the default 50 ms slow-iteration mark
LONG_PAUSE_NS = 5_000_000


class GcPauses:
    def __init__(self) -> None:
        self.collections = [0, 0, 0]  # per generation
        self.total_ns = 0
        self.max_ns = 0
        self.long = 0  # pauses of LONG_PAUSE_NS or more
        self._started_ns = 0
        self._installed = False

    def install(self) -> None:
        if not self._installed:
            gc.callbacks.append(self._on_gc)
            self._installed = True

    def uninstall(self) -> None:
        if self._installed:
            gc.callbacks.remove(self._on_gc)
            self._installed = False

    def _on_gc(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._started_ns = time.perf_counter_ns()
            return
        pause_ns = time.perf_counter_ns() - self._started_ns
        generation = info.get("generation", 0)
        if 0 <= generation < 3:
            self.collections[generation] += 1
        self.total_ns += pause_ns
        self.max_ns = max(self.max_ns, pause_ns)
        self.long += pause_ns >= LONG_PAUSE_NS

    def status(self) -> dict[str, object]:
        return {
            "collections": list(self.collections),
            "total_ms": self.total_ns * 1e-6,
            "max_pause_ms": self.max_ns * 1e-6,
            f"pauses_over_{LONG_PAUSE_NS // 1_000_000}_ms": self.long,
        }
