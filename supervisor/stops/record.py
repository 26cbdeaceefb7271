"""A stop, release or refusal as the compliance log records it (`StopEvent` on /fleetsafe/stops).

The supervisor records every event of its guard in order with the inputs, so that replay
rebuilds the same latch at the same point of the log (`apply_to`), and the audit can list each
stop, its scope, and how long the drones in scope took to obey.
"""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.stops.guard import Event
from supervisor.stops.latch import Release, Scope, Stop, StopLatch

STOP_TOPIC = "/fleetsafe/stops"


@dataclass(frozen=True, slots=True)
class StopRecord:
    event: str  # "stop", "release" or "refused"
    stop_id: str
    scope: Scope | None
    action: str
    operator_id: str
    reason: str
    stamp_ns: int  # the message's own stamp (the signer's clock); 0 for a refusal
    released: tuple[str, ...] = ()  # a release: the stop ids it released
    refusal: str = ""  # a refusal: reason and detail
    message: str = ""  # a refusal: which message kind was refused
    payload: bytes = b""  # a stop: the signed message (empty for an interlock's own)

    @classmethod
    def of(cls, e: Event) -> StopRecord:
        if e.stop is not None:
            s = e.stop
            return cls("stop", s.stop_id, s.scope, s.action, s.operator_id, s.reason,
                       s.stamp_ns, payload=s.payload)  # fmt: skip
        if e.release is not None:
            r = e.release
            ids = tuple(s.stop_id for s in e.released)
            return cls("release", "", r.scope, "", r.operator_id, r.reason, r.stamp_ns, ids)
        ref = e.refused
        why = "" if ref is None else f"{ref.reason} {ref.detail}".strip()
        op = "" if ref is None or ref.operator_id is None else ref.operator_id
        return cls("refused", "", None, "", op, "", 0, refusal=why, message=e.message)

    def to_stop(self) -> Stop:
        assert self.scope is not None
        return Stop(self.stop_id, self.scope, self.action, self.reason, self.operator_id,
                    self.stamp_ns, self.payload)  # fmt: skip

    def apply_to(self, latch: StopLatch) -> None:
        """What the supervisor's latch did on this event, exactly (replay)."""
        if self.event == "stop":
            latch.apply(self.to_stop())
        elif self.event == "release" and self.scope is not None:
            latch.release(Release(self.scope, self.reason, self.operator_id, self.stamp_ns))
