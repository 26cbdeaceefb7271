"""Where transport callbacks leave raw inputs for the decision loop: the newest per key.

A callback stores (kind, key, payload, recv_ns) under its key in a dict, behind a lock held for
one assignment, and, if the loop is asleep, rings its doorbell (`Doorbell`); it never decodes
and never waits on the loop. An input that arrives while an older one on the same key is still
waiting replaces it (counted as `superseded`): a newer pose, command or detector frame makes
the older one irrelevant, so under overload the loop always works on the freshest state and
its backlog is bounded by the number of keys, instead of growing and answering ever older
commands.

`drain` hands the loop everything pending, in the order each key first arrived (so a pose
published before its command is applied before it).

`push_many` stores a whole pass of a transport ring's samples (ZenohTransport drains its rings
on the loop's thread, `RingCallback`) as `push` stores each, under one lock and one call. With
passes of 250 commands and 50 poses (500 drones at 50 Hz), taking a pass from the rings into
the inbox cost ~1.2 µs of the decision thread per command through a callback and a `push` per
sample, ~0.5 µs through `push_many` (in process, rings of stand-in samples).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Sequence
from typing import Literal

from supervisor.core.clock import Clock

Kind = Literal["pose", "cmd_vel", "detections"]
# kind, key, payload, recv_ns, and an rmw_zenoh sample's attachment (None for others)
Item = tuple[Kind, str, bytes, int, bytes | None]
Inputs = Sequence[tuple[str, bytes]]  # (key, payload) of one pass of a ring, in arrival order


class Doorbell:
    """`threading.Event`'s `set`, `is_set` and `clear` for one waiting thread, on one lock
    (held: not set), and `wait_and_clear`: sleep until set or `timeout_s`, then clear.

    Why not an Event: the loop sleeps ~2,000 times a second whenever it has nothing to do
    (`supervisor.POLL_IDLE_S`), and an `Event.wait` builds a Condition's waiter lock in Python
    each time. One sleep of 0.5 ms cost this thread 19.9-22.3 µs of CPU through an Event,
    16.3-17.1 through the lock (CPU time of the sleeping thread, 6,000 sleeps, two rounds;
    `time.sleep` 13.6-15.1): at 10 drones, where the loop is idle most of the time, that is
    ~10 ms of CPU a second (figures in docs/service.md, "The fourth round")."""

    __slots__ = ("_lock",)

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._lock.acquire()

    def is_set(self) -> bool:
        return not self._lock.locked()

    def set(self) -> None:
        with contextlib.suppress(RuntimeError):  # already set (two threads rang at once)
            self._lock.release()

    def clear(self) -> None:
        self._lock.acquire(False)

    def wait_and_clear(self, timeout_s: float) -> None:
        # acquiring takes the set state (clears it); a timeout leaves it clear
        self._lock.acquire(True, max(0.0, timeout_s))


class Inbox:
    def __init__(self, clock: Clock, max_keys: int = 1_000_000) -> None:
        self._clock = clock
        self._pending: dict[str, Item] = {}
        self._lock = threading.Lock()
        self._max_keys = max_keys
        self._ready = Doorbell()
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
        if self._pending:
            self._ready.clear()
        else:
            self._ready.wait_and_clear(timeout_s)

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
