"""`ShardMembership`: which drones this supervisor serves, from the live supervisors.

Supervisors announce themselves with the liveliness token `fleetsafe/supervisor/<sid>/alive`.
This component subscribes to those tokens (with history, so members already up are seen at
once), keeps the set of live members and the rendezvous assignment over them, and answers, per
tick, `served_mask(now_ns)`: a boolean per drone of the fleet config, in its order.

- This supervisor is always a member: until the others' tokens arrive it serves everything,
  which only doubles commands for a moment (the shim takes the most restrictive fresh one).
- A member's token disappears when its session closes (at once for a killed process, whose TCP
  connection the kernel closes) or when its lease expires (a frozen process or a cut link: set
  `transport/link/tx/lease` short on the supervisors). Its drones then move at once.
- A drone this supervisor loses to a member that joined is still served for `handoff_s`
  (overlap, never a gap); a drone it gains is served at once.

Thread-safe: the liveliness callback (zenoh's thread) and the service's loop may call it
concurrently. The clock is injected; every change is kept in `changes` for figures and logs.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from supervisor.core.clock import Clock
from supervisor.deploy import rendezvous
from supervisor.wire import keys

log = logging.getLogger("fleetsafe.deploy")

ALIVE_PATTERN = f"{keys.PREFIX}/supervisor/*/alive"


def supervisor_of(key: str) -> str | None:
    parts = key.split("/")
    if len(parts) == 4 and parts[0] == keys.PREFIX and parts[1] == "supervisor":
        return parts[2] if parts[3] == "alive" else None
    return None


@dataclass(frozen=True)
class Change:
    stamp_ns: int
    members: tuple[str, ...]
    gained: tuple[str, ...]
    lost: tuple[str, ...]


class ShardMembership:
    def __init__(
        self,
        self_id: str,
        drone_ids: Sequence[str],
        clock: Clock,
        *,
        replicas: int = 1,
        handoff_s: float = 0.1,
        on_change: Callable[[Change], None] | None = None,
    ) -> None:
        if handoff_s < 0.0:
            raise ValueError("handoff_s must be non-negative")
        self.self_id = self_id
        self.drone_ids = tuple(drone_ids)
        self.replicas = replicas
        self.handoff_ns = round(handoff_s * 1e9)
        self._clock = clock
        self._on_change = on_change
        self._index = {d: i for i, d in enumerate(self.drone_ids)}
        self._lock = threading.Lock()
        self._others: set[str] = set()
        self._handoff_until = np.zeros(len(self.drone_ids), dtype=np.int64)
        self._owned = np.ones(len(self.drone_ids), dtype=bool)
        self._owned.setflags(write=False)
        self.changes: deque[Change] = deque(maxlen=1000)  # the latest, for figures and logs
        self.version = 0
        self._subscriber: Any = None

    # ------------------------------------------------------------------ membership events
    def members(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(sorted({self.self_id, *self._others}))

    def joined(self, sid: str, now_ns: int | None = None) -> None:
        self._update(sid, present=True, now_ns=now_ns)

    def left(self, sid: str, now_ns: int | None = None) -> None:
        self._update(sid, present=False, now_ns=now_ns)

    def _update(self, sid: str, *, present: bool, now_ns: int | None) -> None:
        if sid == self.self_id:
            return
        now = self._clock.now_ns() if now_ns is None else now_ns
        with self._lock:
            if present == (sid in self._others):
                return
            (self._others.add if present else self._others.discard)(sid)
            members = tuple(sorted({self.self_id, *self._others}))
            mine = rendezvous.shard(members, self.drone_ids, self.self_id, self.replicas)
            owned = np.fromiter((d in mine for d in self.drone_ids), bool, len(self.drone_ids))
            lost = self._owned & ~owned
            self._handoff_until[lost] = now + self.handoff_ns
            self._handoff_until[owned] = 0
            change = Change(
                now,
                members,
                tuple(d for d, g in zip(self.drone_ids, owned & ~self._owned, strict=True) if g),
                tuple(d for d, x in zip(self.drone_ids, lost, strict=True) if x),
            )
            owned.setflags(write=False)
            self._owned = owned
            self.version += 1
            self.changes.append(change)
        log.info("members %s: +%d -%d drones", members, len(change.gained), len(change.lost))
        if self._on_change is not None:
            self._on_change(change)

    # ------------------------------------------------------------------ per-tick queries
    def served_mask(self, now_ns: int) -> np.ndarray:
        """Read-only bool per drone (fleet order): owned, or lost less than handoff_s ago."""
        with self._lock:
            owned = self._owned
            handing = self._handoff_until > now_ns
        if not handing.any():
            return owned
        mask = owned | handing
        mask.setflags(write=False)
        return mask

    def serves(self, drone_id: str, now_ns: int) -> bool:
        i = self._index.get(drone_id)
        if i is None:
            return False
        with self._lock:
            return bool(self._owned[i] or self._handoff_until[i] > now_ns)

    def owned_ids(self) -> frozenset[str]:
        with self._lock:
            return frozenset(d for d, o in zip(self.drone_ids, self._owned, strict=True) if o)

    # ------------------------------------------------------------------ zenoh
    def attach(self, session: Any) -> None:
        """Subscribe to the supervisors' liveliness tokens on a zenoh session."""
        import zenoh

        def on_sample(sample: zenoh.Sample) -> None:
            sid = supervisor_of(str(sample.key_expr))
            if sid is not None:
                self._update(sid, present=sample.kind == zenoh.SampleKind.PUT, now_ns=None)

        self._subscriber = session.liveliness().declare_subscriber(
            ALIVE_PATTERN, on_sample, history=True
        )

    def close(self) -> None:
        if self._subscriber is not None:
            self._subscriber.undeclare()
            self._subscriber = None
