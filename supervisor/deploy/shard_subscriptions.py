"""`ShardSubscriptions`: a shard subscribes to its own drones' inputs only, and follows changes.

With wildcard subscriptions every shard receives every drone's poses and commands and drops
the ones it does not serve: the router's fan-out and each shard's per-message cost grow with
the fleet, not with the shard. This declares one zenoh subscriber per served drone and input
key instead, so the router delivers each input to the shards that serve that drone, and
re-declares them on a worker thread when the membership changes (never from zenoh's callback
thread). A drone lost to another shard keeps its subscriptions through the handoff.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from supervisor.core.clock import Clock
from supervisor.deploy.membership import ShardMembership

Callback = Callable[[str, bytes], None]
SYNC_PERIOD_S = 0.05  # handoffs end on this grid at the latest


class ShardSubscriptions:
    def __init__(self, session: Any, membership: ShardMembership, clock: Clock) -> None:
        self.session = session
        self.membership = membership
        self._clock = clock
        self._wanted: dict[str, list[tuple[str, Callback]]] = {}  # drone -> (key, callback)
        self._active: dict[tuple[str, int], Any] = {}  # (key, callback id) -> subscriber
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seen_version = -1
        self.declared = 0
        self.undeclared = 0

    def add(self, drone: str, key: str, callback: Callback) -> None:
        with self._lock:
            self._wanted.setdefault(drone, []).append((key, callback))
        self._wake.set()

    def start(self) -> None:
        self.sync()
        self._thread = threading.Thread(target=self._run, name="fleetsafe-shard-subs", daemon=True)
        self._thread.start()

    def changed(self) -> None:
        """Call on a membership change (any thread): the worker re-synchronizes."""
        self._wake.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(SYNC_PERIOD_S)
            self._wake.clear()
            if not self._stop.is_set():
                self.sync()

    def sync(self) -> None:
        """Declare what is served and not yet subscribed; undeclare what is no longer served."""
        import zenoh

        mask = self.membership.served_mask(self._clock.now_ns())
        served = {d for d, s in zip(self.membership.drone_ids, mask, strict=True) if s}
        with self._lock:
            wanted = {
                (key, id(cb)): cb
                for d, subs in self._wanted.items()
                if d in served
                for key, cb in subs
            }
        for ident in [i for i in self._active if i not in wanted]:
            self._active.pop(ident).undeclare()
            self.undeclared += 1
        for ident, cb in wanted.items():
            if ident in self._active:
                continue

            def on_sample(sample: zenoh.Sample, cb: Callback = cb) -> None:
                cb(str(sample.key_expr), sample.payload.to_bytes())

            handler = zenoh.handlers.Callback(on_sample, indirect=False)
            self._active[ident] = self.session.declare_subscriber(ident[0], handler)
            self.declared += 1

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for sub in self._active.values():
            sub.undeclare()
        self._active.clear()
