"""Where transport callbacks leave raw inputs for the decision loop.

A callback does one `deque.append` (atomic under the GIL) and, if the loop is asleep, sets an
event; it never decodes, never takes a lock the loop holds, and never waits. The loop drains
everything that arrived since its last iteration and serves it with one `decide`.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Literal

from supervisor.core.clock import Clock

Kind = Literal["pose", "cmd_vel", "detections"]
Item = tuple[Kind, str, bytes, int]  # kind, key, payload, recv_ns


class Inbox:
    def __init__(self, clock: Clock, max_items: int = 200_000) -> None:
        self._clock = clock
        self._items: deque[Item] = deque()
        self._max_items = max_items
        self._ready = threading.Event()
        self.dropped = 0  # items refused because the loop fell this far behind

    def push(self, kind: Kind, key: str, payload: bytes) -> None:
        if len(self._items) >= self._max_items:
            self.dropped += 1
            return
        self._items.append((kind, key, payload, self._clock.now_ns()))
        if not self._ready.is_set():
            self._ready.set()

    def wait(self, timeout_s: float) -> None:
        """Sleep until something arrives or the timeout passes."""
        if not self._items:
            self._ready.wait(timeout_s)
        self._ready.clear()

    def wake(self) -> None:
        self._ready.set()

    def drain(self) -> list[Item]:
        items = self._items
        out: list[Item] = []
        pop = items.popleft
        for _ in range(len(items)):
            out.append(pop())
        return out

    def __len__(self) -> int:
        return len(self._items)
