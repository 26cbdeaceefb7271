"""Runs of records the recorder's full queue dropped: where each began, and its resync.

A full queue never blocks the decision loop: it drops the record and counts it. The count
alone says that inputs are missing from the log, not where, so an audit that recomputes the
decisions from the logged inputs could only excuse a difference anywhere in a log with any
drop. Marking the runs makes the excuse positional:

- the first record dropped in a run queues a `RecorderDropsBegin` (the one record queued past
  the limit, once per run);
- the first record queued once the queue has drained below `resume_below` is preceded by a
  `RecorderResync`: every input the service met on each key that lost one in the run (its
  last accepted input and its last refusal, in the order the service met them), so that a
  replay that applies it has the service's input state again.

A writer that dies is a run of its own: the items it took are lost, and the restarted writer's
file begins with a Snapshot the recorder's sender builds from what the service had met by the
restart, while the items still queued behind it were decided earlier. So a restart asks for a
resync of every key (`request_all`), queued by the decision thread at the first record after
it; the audit counts the decisions between the file's `RecorderGap` and that resync as inside
the run.

Decisions between the two may have been made on inputs the log lacks; those after the resync
are recomputed exactly (replay.recompute applies it, the audit judges them strictly). The
input state is a function of each key's last accepted input and last refusal, in order
(`snapshot.StateSnapshot` rests on the same rule), so re-applying them is exact whether or not
the log already holds them. The half-empty threshold keeps a queue that hovers at its limit
from writing a resync for every record it accepts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from supervisor.recording import transfer

# (the order the service met it in, the packed input), per key (the recorder's own tables)
Met = dict[str, tuple[int, transfer.Packed]]


def in_order(*tables: Met) -> list[transfer.Packed]:
    """Every input of `tables`, in the order the service met them (each table is copied in
    one C call: the recorder's sender thread reads the decision thread's tables)."""
    met = [e for table in tables for e in [*table.values()]]
    met.sort(key=lambda e: e[0])
    return [packed for _, packed in met]


@dataclass
class DropRuns:
    resume_below: int  # a run ends at the first record queued below this queue length
    runs: int = 0  # runs begun so far
    _since_ns: int = 0  # the open run's first drop
    _keys: dict[str, None] = field(default_factory=dict)  # keys that lost an input, in order
    _all: bool = False  # a writer restart asked for every key

    def begin(self, stamp_ns: int, dropped_before: int) -> transfer.Packed:
        """A run's first drop, at `stamp_ns` (the service's clock): its marker item."""
        self.runs += 1
        self._since_ns = stamp_ns
        self._keys.clear()
        return transfer.drops_begin(stamp_ns, dropped_before)

    def lost(self, key: str) -> None:
        """An input on `key` was dropped in the open run."""
        self._keys[key] = None

    def request_all(self, stamp_ns: int) -> None:
        """A writer died: the next resync holds every key (the recorder's sender thread)."""
        if not self._all:
            self._all, self._since_ns = True, stamp_ns

    def end(self, stamp_ns: int, dropped: int, accepted: Met, refused: Met) -> transfer.Packed:
        """The resync item that ends the open run: the inputs of every key that lost one,
        from the recorder's tables of what the service met last, in the order it met them."""
        if self._all:
            state = in_order(accepted, refused)
        else:
            met = [e for k in self._keys for e in (accepted.get(k), refused.get(k)) if e]
            met.sort(key=lambda e: e[0])
            state = [packed for _, packed in met]
        self._keys.clear()
        self._all = False
        return transfer.resync(stamp_ns, dropped, self._since_ns, state)
