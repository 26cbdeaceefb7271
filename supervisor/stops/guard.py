"""`StopGuard`: the latch fed by signed messages and by facility interlocks' heartbeats.

Both the shim and the supervisor run one. Messages are verified (`envelope.Verifier`), then:
- a stop is latched;
- a release releases the stops of its exact scope stamped at or before it;
- an interlock heartbeat refreshes that interlock's watch; a heartbeat saying `tripped` latches
  the interlock's stop (in case its stop message was lost).
`poll` latches the stop of every interlock whose heartbeat has been silent past its timeout:
silence is not "clear". Interlocks are configured (watched from the guard's start, so one that
never speaks stops its scope after its timeout) or learned from their first heartbeat. While an
interlock is silent or tripped its stop comes back after a release; a learned interlock that is
silent when its scope is released is forgotten (the release is the operator's acknowledgement).

Pure: every clock is a parameter (`now_ns` monotonic for timeouts, `wall_ns` for stamps).
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass, replace

from supervisor.stops.envelope import Heartbeat, Refused, Verifier
from supervisor.stops.latch import Release, Scope, Stop, StopLatch

MAX_EVENTS = 1024


@dataclass(frozen=True, slots=True)
class InterlockConfig:
    interlock_id: str
    scope: Scope
    action: str
    timeout_ns: int


@dataclass(slots=True)
class _Watch:
    config: InterlockConfig
    configured: bool
    last_rx_ns: int
    tripped: bool = False
    stop_id: str | None = None  # its stop while latched
    acknowledged: bool = False  # learned, and its scope released while it was silent


@dataclass(frozen=True, slots=True)
class Event:
    """What happened, for the owner's log and compliance record."""

    kind: str  # "stop", "release", "refused"
    stamp_ns: int  # the receiver's wall clock
    stop: Stop | None = None
    release: Release | None = None
    released: tuple[Stop, ...] = ()
    refused: Refused | None = None
    message: str = ""  # which message kind was refused


class StopGuard:
    def __init__(
        self,
        verifier: Verifier,
        interlocks: Iterable[InterlockConfig] = (),
        now_ns: int = 0,
    ) -> None:
        self.verifier = verifier
        self.latch = StopLatch()
        self.watches = {c.interlock_id: _Watch(c, True, now_ns) for c in interlocks}
        self.refusals: Counter[str] = Counter()
        self.events: deque[Event] = deque(maxlen=MAX_EVENTS)

    # ------------------------------------------------------------------ messages
    def on_stop(self, payload: bytes, wall_ns: int) -> Stop | Refused:
        """Verify and latch a stop. One stamped ahead of this clock is ordered at its arrival
        (`wall_ns`), so that a release issued after it here releases it."""
        stop = self.verifier.open_stop(payload, wall_ns)
        if isinstance(stop, Refused):
            return self._refuse("stop", stop, wall_ns)
        if stop.stamp_ns > wall_ns:
            stop = replace(stop, stamp_ns=wall_ns)
        self._latch(stop, wall_ns)
        return stop

    def on_release(self, payload: bytes, now_ns: int, wall_ns: int) -> list[Stop] | Refused:
        release = self.verifier.open_release(payload, wall_ns)
        if isinstance(release, Refused):
            return self._refuse("release", release, wall_ns)
        gone = self.latch.release(release)
        for w in list(self.watches.values()):
            if w.config.scope.key == release.scope.key:
                w.stop_id = None
                silent = now_ns - w.last_rx_ns > w.config.timeout_ns
                w.acknowledged = silent and not w.configured
        self.events.append(Event("release", wall_ns, release=release, released=tuple(gone)))
        return gone

    def on_heartbeat(
        self, payload: bytes, key_expr: str, now_ns: int, wall_ns: int
    ) -> Heartbeat | Refused:
        hb = self.verifier.open_heartbeat(payload, key_expr, wall_ns)
        if isinstance(hb, Refused):
            return self._refuse("heartbeat", hb, wall_ns)
        w = self.watches.get(hb.interlock_id)
        if w is None:
            config = InterlockConfig(hb.interlock_id, hb.scope, hb.action, hb.timeout_ns)
            w = self.watches[hb.interlock_id] = _Watch(config, False, now_ns)
        w.last_rx_ns, w.tripped, w.acknowledged = now_ns, hb.tripped, False
        if hb.tripped:
            self._interlock_stop(w, "tripped", wall_ns)
        return hb

    # ------------------------------------------------------------------ time
    def poll(self, now_ns: int, wall_ns: int) -> list[Stop]:
        """Latch the stop of every silent interlock; returns the stops newly latched."""
        out = []
        for iid, w in list(self.watches.items()):
            if now_ns - w.last_rx_ns <= w.config.timeout_ns:
                continue
            if w.acknowledged:
                del self.watches[iid]  # learned, silent, and released: forgotten
                continue
            stop = self._interlock_stop(w, "heartbeat silent", wall_ns)
            if stop is not None:
                out.append(stop)
        return out

    def adopt(self, stops: Iterable[Stop], wall_ns: int) -> int:
        """Latch stops read back from another holder (already verified); returns how many."""
        return sum(self._latch(s, wall_ns) for s in stops)

    # ------------------------------------------------------------------ internals
    def _interlock_stop(self, w: _Watch, why: str, wall_ns: int) -> Stop | None:
        if w.stop_id is not None and w.stop_id in self.latch.stops:
            return None
        c = w.config
        stop = Stop(
            stop_id=f"{c.interlock_id}@{wall_ns}",
            scope=c.scope,
            action=c.action,
            reason=f"interlock {c.interlock_id}: {why}",
            operator_id=c.interlock_id,
            stamp_ns=wall_ns,
        )
        if not self._latch(stop, wall_ns):
            return None
        w.stop_id = stop.stop_id
        return stop

    def _latch(self, stop: Stop, wall_ns: int) -> bool:
        new = self.latch.apply(stop)
        if new:
            self.events.append(Event("stop", wall_ns, stop=stop))
        return new

    def _refuse(self, message: str, refused: Refused, wall_ns: int) -> Refused:
        self.refusals[f"{message}:{refused.reason}"] += 1
        self.events.append(Event("refused", wall_ns, refused=refused, message=message))
        return refused

    def drain_events(self) -> list[Event]:
        out = list(self.events)
        self.events.clear()
        return out

    def status(self) -> dict[str, object]:
        return {
            "active": [
                {
                    "stop_id": s.stop_id,
                    "scope": s.scope.label,
                    "action": s.action,
                    "operator_id": s.operator_id,
                    "reason": s.reason,
                    "stamp_ns": s.stamp_ns,
                }
                for s in self.latch.active()
            ],
            "refusals": dict(self.refusals),
            "interlocks": sorted(self.watches),
        }
