"""`ShardSubscriptions`: a shard subscribes to its own drones' inputs only, and follows changes.

With wildcard subscriptions every shard receives every drone's poses and commands and drops
the ones it does not serve: the router's fan-out and each shard's per-message cost grow with
the fleet, not with the shard. This declares one zenoh subscriber per served drone and input
key instead, so the router delivers each input to the shards that serve that drone, and
re-declares them on a worker thread when the membership changes (never from zenoh's callback
thread). A drone lost to another shard keeps its subscriptions through the handoff.

With `ring` > 0 (what `fleetsafe shard` uses) each subscriber holds its samples in a zenoh
`RingChannel` of that many, and `poll` (the shard's decision loop, through ShardedTransport)
takes them on the loop's thread, the newest per key, the others counted in `superseded`. With
direct callbacks (`ring` = 0), zenoh's receive thread waited for the interpreter per sample:
once a shard was busy, the router's queue towards it grew, every input arrived older than its
timeout, and the shard answered every command with a fail-safe hover (`fleetsafe bench scale
--shards 1 --drones 300`, 18 Dec: 0 % answered, 58,050 hovers). A ring drops the oldest
samples instead, with no Python work, and the receive thread never waits.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from supervisor.core.clock import Clock
from supervisor.deploy.membership import ShardMembership

Callback = Callable[[str, bytes], None]
SYNC_PERIOD_S = 0.05  # handoffs end on this grid at the latest
log = logging.getLogger("fleetsafe.shard")


def _kind(key: str) -> str:
    """A drone's input key's kind: "pose" (fleetsafe's pose, a ROS 2 odometry) or "cmd_vel"."""
    return "pose" if key.endswith(("/pose", "/odom")) else "cmd_vel"


class ShardSubscriptions:
    def __init__(
        self, session: Any, membership: ShardMembership, clock: Clock, ring: int = 0
    ) -> None:
        self.session = session
        self.membership = membership
        self._clock = clock
        self.ring = ring
        self._wanted: dict[str, list[tuple[str, Callback]]] = {}  # drone -> (key, callback)
        self._active: dict[tuple[str, int], Any] = {}  # (key, callback id) -> subscriber
        # ring mode: what `poll` drains, poses before commands (replaced whole on a change,
        # so the loop reads it without a lock); superseded samples per input kind
        self._rings: tuple[tuple[Any, Callback], ...] = ()
        self.superseded: dict[str, int] = {}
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
        mask = self.membership.served_mask(self._clock.now_ns())
        served = {d for d, s in zip(self.membership.drone_ids, mask, strict=True) if s}
        with self._lock:
            wanted = {
                (key, id(cb)): cb
                for d, subs in self._wanted.items()
                if d in served
                for key, cb in subs
            }
        gone = [i for i in self._active if i not in wanted]
        if gone and self.ring > 0:  # out of what the loop polls before they are undeclared
            self._rings = tuple((s, cb) for i, (s, cb) in self._ring_entries() if i not in gone)
        for ident in gone:
            sub = self._active.pop(ident)
            (sub[0] if self.ring > 0 else sub).undeclare()
            self.undeclared += 1
        added = False
        for ident, cb in wanted.items():
            if ident in self._active:
                continue
            if self.ring > 0:
                channel: Any = zenoh.handlers.RingChannel(self.ring)
                self._active[ident] = (self.session.declare_subscriber(ident[0], channel), cb)
                added = True
            else:

                def on_sample(sample: zenoh.Sample, cb: Callback = cb) -> None:
                    cb(str(sample.key_expr), sample.payload.to_bytes())

                handler = zenoh.handlers.Callback(on_sample, indirect=False)
                self._active[ident] = self.session.declare_subscriber(ident[0], handler)
            self.declared += 1
        if added:
            self._rings = tuple((s, cb) for _, (s, cb) in self._ring_entries())

    def _ring_entries(self) -> list[tuple[tuple[str, int], tuple[Any, Callback]]]:
        """The active ring subscribers, poses first (a pose and a command that arrived in one
        pass are applied in that order, as ZenohTransport's rings do)."""
        entries = list(self._active.items())
        entries.sort(key=lambda e: _kind(e[0][0]) != "pose")
        return entries

    def poll(self) -> int:
        """Ring mode, on the decision loop's thread: per subscriber, its newest sample to its
        callback (commands' rings taken first, delivered after the poses'); how many."""
        rings = self._rings
        taken = []
        for sub, cb in reversed(rings):
            newest, n = None, 0
            try:
                while (sample := sub.try_recv()) is not None:
                    newest, n = sample, n + 1
            except zenoh.ZError:  # undeclared by a handoff since this pass began
                continue
            if newest is not None:
                taken.append((cb, newest, n - 1))
        for cb, sample, superseded in reversed(taken):
            key = str(sample.key_expr)
            if superseded:
                kind = _kind(key)
                self.superseded[kind] = self.superseded.get(kind, 0) + superseded
            try:
                cb(key, sample.payload.to_bytes())
            except Exception:  # a callback must never stop the others
                log.exception("input callback failed on %s", key)
        return len(taken)

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._rings = ()
        for sub in self._active.values():
            (sub[0] if self.ring > 0 else sub).undeclare()
        self._active.clear()
