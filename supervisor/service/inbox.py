"""Where transport callbacks leave raw inputs for the decision loop: the newest per key.

A callback stores (kind, key, payload, recv_ns) under its key in a dict, behind a lock held for
one assignment, and, if the loop is asleep, sets an event; it never decodes and never waits on
the loop. An input that arrives while an older one on the same key is still waiting replaces
it (counted as `superseded`): a newer pose, command or detector frame makes the older one
irrelevant, so under overload the loop always works on the freshest state and its backlog is
bounded by the number of keys, instead of growing and answering ever older commands.

`drain` hands the loop everything pending, in the order each key first arrived (so a pose
published before its command is applied before it).
"""

from __future__ import annotations

import threading
from typing import Literal

from supervisor.core.clock import Clock

Kind = Literal["pose", "cmd_vel", "detections"]
# kind, key, payload, recv_ns, and an rmw_zenoh sample's attachment (None for others)
Item = tuple[Kind, str, bytes, int, bytes | None]


class Inbox:
    def __init__(self, clock: Clock, max_keys: int = 1_000_000) -> None:
        self._clock = clock
        self._pending: dict[str, Item] = {}
        self._lock = threading.Lock()
        self._max_keys = max_keys
        self._ready = threading.Event()
        self.superseded = 0  # inputs replaced by a newer one on the same key before the loop ran
        self.dropped = 0  # inputs on new keys refused because `max_keys` were pending
        self.received = {"pose": 0, "cmd_vel": 0, "detections": 0}

    def push(
        self,
        kind: Kind,
        key: str,
        payload: bytes,
        wake: bool = True,
        attachment: bytes | None = None,
    ) -> None:
        """Store the input; `wake=False` when the caller runs the next iteration itself;
        `attachment`: an rmw_zenoh sample's."""
        item = (kind, key, payload, self._clock.now_ns(), attachment)
        with self._lock:
            self.received[kind] += 1
            pending = self._pending
            if key in pending:
                self.superseded += 1
            elif len(pending) >= self._max_keys:
                self.dropped += 1
                return
            pending[key] = item
        if wake and not self._ready.is_set():
            self._ready.set()

    def wait(self, timeout_s: float) -> None:
        """Sleep until something arrives or the timeout passes."""
        if not self._pending:
            self._ready.wait(timeout_s)
        self._ready.clear()

    def wake(self) -> None:
        self._ready.set()

    def drain(self) -> list[Item]:
        with self._lock:
            pending, self._pending = self._pending, {}
        return list(pending.values())

    def __len__(self) -> int:
        return len(self._pending)
