"""The service's observer interface: what a recorder (or any audit sink) is told, and when.

The service calls a sink from its decision-loop thread only, never from a zenoh callback, and a
sink must not block: it should copy or enqueue what it needs and return (the MCAP recorder writes
on its own thread). `value` objects are frozen, and a `DecisionBatch`'s arrays are never mutated
after `decide` returns, so a sink may keep references without copying.

Call order per loop iteration: `on_input` for every input drained from the inbox (in arrival
order, with the supervisor clock's `recv_ns`), then `on_decisions` for the batch that served them.
`close` is called once at shutdown, after the last `on_decisions`; it may block to finish files.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, Protocol

from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Pose, Rejected, VelocityCommand
from supervisor.stops.record import StopRecord

InputKind = Literal["pose", "cmd_vel", "detections", "rejected", "stop"]
InputValue = Pose | VelocityCommand | Detections | Rejected | StopRecord


class DecisionSink(Protocol):
    def on_input(self, kind: InputKind, key: str, recv_ns: int, value: InputValue) -> None:
        """One decoded (or rejected) input, as it was applied to the state."""

    def on_decisions(
        self,
        batch: DecisionBatch,
        drone_indices: Sequence[int],
        reasons: Sequence[str] | None = None,
    ) -> None:
        """A decision batch and the rows of it (indices into the batch, whose `drone_ids` name
        the drones) that were published: served commands and watchdog outputs. A batch may
        cover only the drones whose commands arrived; rows not listed were not sent.
        `reasons`: each listed row's `batch.reason(row)`, as its outputs said it (the service
        passes them, spelled once; other callers may leave the sink to spell them)."""

    def close(self) -> None:
        """Flush and finish; called once when the service stops."""

    def health(self) -> dict[str, object]:
        """Counters for the status queryable: records dropped, errors, files written."""


class NullSink:
    """The default sink: records nothing."""

    def on_input(self, kind: InputKind, key: str, recv_ns: int, value: InputValue) -> None:
        return None

    def on_decisions(
        self,
        batch: DecisionBatch,
        drone_indices: Sequence[int],
        reasons: Sequence[str] | None = None,
    ) -> None:
        return None

    def close(self) -> None:
        return None

    def health(self) -> dict[str, object]:
        return {"kind": "none"}
