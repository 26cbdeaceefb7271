"""`MaskedOutputs`: the service's `Outputs`, answering only for the drones this shard serves.

The service publishes through `Supervisor.outputs` and tells its recorder the rows it
published: those `serve` was given plus those `watchdog` returns. Wrapped here, `serve` answers
only served rows and `watchdog` reports only served rows, so a shard's log records what the
shard published (`ShardedTransport` already keeps the other rows' messages off the wire). The
clean form of this is in the service itself; see docs/deploy.md, "Integration".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from supervisor.core.decision import DecisionBatch
from supervisor.deploy.membership import ShardMembership


class MaskedOutputs:
    def __init__(self, inner: Any, membership: ShardMembership) -> None:
        self.inner = inner
        self.membership = membership

    def serve(self, batch: DecisionBatch, batch_rows: Sequence[int], *drone_rows: Any) -> None:
        """`serve(batch, rows)` (a whole-fleet batch) or `serve(batch, batch_rows, drone_rows)`
        (a batch of some rows): answered only where the drone row is served."""
        mask = self.membership.served_mask(batch.now_ns)
        if not drone_rows:
            self.inner.serve(batch, [i for i in batch_rows if mask[i]])
            return
        pairs = [(k, i) for k, i in zip(batch_rows, drone_rows[0], strict=True) if mask[i]]
        self.inner.serve(batch, [k for k, _ in pairs], [i for _, i in pairs])

    def watchdog(self, batch: DecisionBatch, served: Sequence[int]) -> list[int]:
        mask = self.membership.served_mask(batch.now_ns)
        return [i for i in self.inner.watchdog(batch, served) if mask[i]]

    def __getattr__(self, name: str) -> Any:  # counters and state read by the status reply
        return getattr(self.inner, name)
