"""Where transport callbacks leave raw inputs for the decision loop: the newest per key.

A callback stores (kind, key, payload, recv_ns) under its key in a dict, behind a lock held for
one assignment, and, if the loop is asleep, sets an event; it never decodes and never waits on
the loop. An input that arrives while an older one on the same key is still waiting replaces
it (counted as `superseded`): a newer pose, command or detector frame makes the older one
irrelevant, so under overload the loop always works on the freshest state and its backlog is
bounded by the number of keys, instead of growing and answering ever older commands.

`drain` hands the loop everything pending, in the order each key first arrived (so a pose
published before its command is applied before it).

`push_many` stores a whole pass of a transport ring's samples (ZenohTransport drains its rings
on the loop's thread, `RingCallback`) as `push` stores each, under one lock and one call. With
passes of 250 commands and 50 poses (500 drones at 50 Hz), taking a pass from the rings into
the inbox cost ~1.2 µs of the decision thread per command through a callback and a `push` per
sample, ~0.5 µs through `push_many` (in process, rings of stand-in samples).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Literal

from supervisor.core.clock import Clock

Kind = Literal["pose", "cmd_vel", "detections"]
# kind, key, payload, recv_ns, and an rmw_zenoh sample's attachment (None for others)
Item = tuple[Kind, str, bytes, int, bytes | None]
Inputs = Sequence[tuple[str, bytes]]  # (key, payload) of one pass of a ring, in arrival order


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

    def push_many(self, kind: Kind, inputs: Inputs) -> None:
        """`push(kind, key, payload)` for each (key, payload) of `inputs`, in order: the same
        items, stamps, counts and wake-up, one lock acquisition for all."""
        if not inputs:
            return
        now_ns = self._clock.now_ns
        max_keys = self._max_keys
        stored = False
        with self._lock:
            self.received[kind] += len(inputs)
            pending = self._pending
            for key, payload in inputs:
                item = (kind, key, payload, now_ns(), None)
                if key in pending:
                    self.superseded += 1
                elif len(pending) >= max_keys:
                    self.dropped += 1
                    continue
                pending[key] = item
                stored = True
        if stored and not self._ready.is_set():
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


class RingCallback:
    """The callback of a ring subscription (`Transport.subscribe` with `ring` > 0): called per
    sample, `callback(key, payload)`, or, by a transport that drains its rings in passes
    (ZenohTransport), `callback.many(inputs)` once per pass with the pass's samples in order."""

    __slots__ = ("_one", "many")

    def __init__(self, one: Callable[[str, bytes], None], many: Callable[[Inputs], None]) -> None:
        self._one = one
        self.many = many

    def __call__(self, key: str, payload: bytes) -> None:
        self._one(key, payload)
