"""`Recorder`: the service's `DecisionSink` that writes the compliance log elsewhere.

The decision loop packs each item into plain values (`transfer`) and enqueues it (one deque
append per call, no lock, no wake-up). A sender thread takes what was queued every `POLL_S`
and hands it, as one message, to the writer (`writer_loop.serve`), which encodes, hash-chains,
compresses and writes.
Where the writer runs is the `placement`:

- "process" (what `fleetsafe run` uses): a writer process of its own (`python -m
  supervisor.recording.writer_loop`, exec'd, never forked; a socket pair between the two).
  The log's encoding then never holds the decision process's interpreter; the decision
  process pays for packing and one socket write per message. A writer that dies or whose disk
  refuses its writes is replaced (`writer_link`: the loss counted, the session continued in
  the next file after a `RecorderGap`), and the service keeps serving throughout.
- "thread": the same writer on a thread of this process (tools, scenario logs, tests).

A full queue drops the record, counts it and never blocks; the count goes into every
checkpoint, so the audit reports it. `stats()`/`health()` show drops, losses and restarts.
The log also says where each run of drops lay (`drop_runs`): a `RecorderDropsBegin` record
where the first record of the run was dropped (queued even though the queue is full: one
per run), and a `RecorderResync` once the queue has drained below half, carrying every input
of the keys that lost one in the run, as the service met them. The audit recomputes the
decisions after it from the service's own input state, and knows which decisions lie inside
a run, where the log lacks inputs that they were decided on.
"""

from __future__ import annotations

import collections
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import repeat, starmap
from pathlib import Path
from typing import Any

from supervisor.core.clock import Clock, SystemClock
from supervisor.core.decision import DecisionBatch
from supervisor.recording import drop_runs, transfer
from supervisor.recording.config import RecorderConfig
from supervisor.recording.session import SessionInfo
from supervisor.recording.writer_link import START_TIMEOUT_S, Flush, Placement, WriterLink

POLL_S = 0.01  # the sender packs and sends what was queued this often
_STOP = object()


class RecorderError(ValueError):
    """The recorder could not start: its writer failed to open the log."""


@dataclass(frozen=True)
class RecorderStats:
    enqueued: int
    dropped: int  # refused by a full queue, or lost with a writer that died
    records_written: int
    queue_depth: int
    files: tuple[Path, ...]
    error: str | None
    writer_restarts: int = 0
    lost_with_writer: int = 0


class Recorder:
    def __init__(
        self,
        config: RecorderConfig,
        session: SessionInfo,
        clock: Clock | None = None,
        monotonic_s: Callable[[], float] = time.monotonic,
        session_id: str | None = None,
        placement: Placement = "thread",
    ) -> None:
        if config.directory is None:
            raise RecorderError("recording.directory is not set")
        config.load_signing_key()  # a bad key file fails here, before anything starts
        self.config = config
        self.placement = placement
        self._session = session
        self._clock = clock or SystemClock()
        self._mono = monotonic_s
        self.session_id = session_id or uuid.uuid4().hex
        self._queue: collections.deque[Any] = collections.deque()
        self._max = config.queue_max_records
        self._enqueued = 0
        self._dropped = 0  # written by the service's thread only
        self._batch_seq = 0
        self._closed = False
        self._fleet_index = {d: i for i, d in enumerate(session.drone_ids)}
        self._wake = threading.Event()
        self._started = threading.Event()
        self._start_error: str | None = None
        # the writer: started, fed, flushed and replaced by the sender thread
        self._link = WriterLink(
            config, session, self.session_id, placement, self._clock, monotonic_s,
            self._state, lambda: self._dropped, self._request_resync,
        )  # fmt: skip
        # per key, the last accepted input and the last refusal, with the order they came in: a
        # restarted writer starts its file with the state snapshot they make (writer_loop)
        self._accepted: dict[str, tuple[int, transfer.Packed]] = {}
        self._refused: dict[str, tuple[int, transfer.Packed]] = {}
        self._observed = 0
        # the run of drops in progress (opened by a drop, ended by a resync), and the flag the
        # hot path reads for it
        self._runs = drop_runs.DropRuns(resume_below=max(1, self._max // 2))
        self._dropping = False
        # the sender thread asks for a resync after a writer restart: the decision thread's
        # test and reset of the request, and the sender's request, under one lock (cold paths)
        self._runs_lock = threading.Lock()
        self._markers = 0  # flush and stop markers queued, and those the sender has met
        self._markers_met = 0
        self._marker_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="fleetsafe-recorder", daemon=True)
        self._thread.start()
        # the writer is started from the sender thread: a writer process's parent-death signal
        # follows the thread that started it, and this one lives as long as the recorder
        if not self._started.wait(START_TIMEOUT_S) or self._start_error is not None:
            self._closed = True
            self._wake.set()
            raise RecorderError(self._start_error or "the recorder's writer did not start")

    # ------------------------------------------------------------------ the sink (hot path)

    # Both calls pack their item here, on the caller's thread (the decision loop), and the
    # sender thread only drains, marshals and sends (`_run`). Why not pack on the sender: it
    # shares the decision thread's interpreter, and on a loaded box the OS preempts it while it
    # holds the interpreter, so the decision loop waited for it longer than it ran. Under
    # `bench e2e --drones 500` the decision thread spent 28 % of its wall time waiting for the
    # interpreter, as long as the sender ran (py-spy --native, 18 Dec); packed here, the same
    # work costs the loop its CPU time and no wait (figures in docs/recording.md). The two
    # calls are written out rather than sharing a helper: a call less per input.
    def on_input(self, kind: str, key: str, recv_ns: int, value: Any) -> None:
        # full: dropped, but for an operator's stop or release, kept even so: rare, signed (no
        # client floods them), and without it the audit cannot judge the stop
        if (len(self._queue) >= self._max or self._closed) and (
            self._closed or kind != "stop" or value.event == "refused"
        ):
            self._drop_input(kind, key, recv_ns, value)
            return
        try:
            packed = transfer.pack_input(kind, key, recv_ns, value)
        except Exception:  # a value the log cannot hold: counted as lost, never raised
            self._dropped += 1
            return
        if self._dropping:
            self._maybe_resync(recv_ns)
        # per key, the last accepted input and the last refusal, for a restarted writer
        self._observed += 1
        if packed[0] != "R":
            self._accepted[key] = (self._observed, packed)
        elif packed[4] in self._fleet_index or packed[5] is not None:  # a drone's or source's
            self._refused[key] = (self._observed, packed)
        self._queue.append(packed)  # deque.append is atomic: no lock
        self._enqueued += 1

    def on_decisions(
        self,
        batch: DecisionBatch,
        drone_indices: Sequence[int],
        reasons: Sequence[str] | None = None,
    ) -> None:
        self._batch_seq += 1
        if not len(drone_indices):
            return
        if len(self._queue) >= self._max or self._closed:
            self._dropped += 1
            if not self._closed:
                self._begin_run(batch.now_ns)
            return
        if self._dropping:
            self._maybe_resync(batch.now_ns)
        try:
            packed = transfer.pack_decisions(
                batch, tuple(drone_indices), self._batch_seq, self._fleet_index,
                self._session.drone_ids, reasons,
            )  # fmt: skip
        except Exception:  # as in on_input
            self._dropped += 1
            return
        self._queue.append(packed)
        self._enqueued += 1

    # ------------------------------------------------------------------ runs of drops (cold)

    def _drop_input(self, kind: str, key: str, recv_ns: int, value: Any) -> None:
        """An input the full queue cannot take: counted, and still noted as the last the
        service met on its key (for the resync that ends the run, and a restarted writer's
        Snapshot). Runs only while the queue is full."""
        self._dropped += 1
        if self._closed:
            return
        try:
            packed = transfer.pack_input(kind, key, recv_ns, value)
        except Exception:  # not loggable at all: nothing to resync
            packed = None
        if packed is not None and packed[0] != "S":  # a refused stop message holds no state
            self._observed += 1
            if packed[0] != "R":
                self._accepted[key] = (self._observed, packed)
                self._runs.lost(key)
            elif packed[4] in self._fleet_index or packed[5] is not None:
                self._refused[key] = (self._observed, packed)
                self._runs.lost(key)
        self._begin_run(recv_ns)

    def _begin_run(self, stamp_ns: int) -> None:
        """A record was dropped: the first of a run queues its marker, past the limit."""
        if self._dropping:
            return
        self._dropping = True
        self._queue.append(self._runs.begin(stamp_ns, self._dropped_total() - 1))
        self._enqueued += 1

    def _maybe_resync(self, stamp_ns: int) -> None:
        """The queue has room again (below half): the run ends with its resync, queued on
        this thread, before the record being queued, so it holds exactly the inputs met
        before that record."""
        if len(self._queue) >= self._runs.resume_below:
            return
        with self._runs_lock:
            self._dropping = False
            # the tables are the decision thread's own: copied here, on it
            item = self._runs.end(stamp_ns, self._dropped_total(), self._accepted, self._refused)
        self._queue.append(item)
        self._enqueued += 1

    def _request_resync(self) -> None:
        """After a writer restart (the sender thread): a resync of every key, queued by the
        decision thread at its next record (`drop_runs`)."""
        with self._runs_lock:
            self._runs.request_all(self._clock.now_ns())
            self._dropping = True

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._queue_marker(_STOP)
        self._wake.set()
        self._thread.join()

    # ------------------------------------------------------------------ for the service

    def stats(self) -> RecorderStats:
        link = self._link
        p = link.progress
        return RecorderStats(
            enqueued=self._enqueued,
            dropped=self._dropped + link.lost,
            records_written=int(p[1]),
            queue_depth=len(self._queue),
            files=tuple(Path(f) for f in link.files),
            error=p[5],
            writer_restarts=link.restarts,
            lost_with_writer=link.lost,
        )

    def health(self) -> dict[str, object]:
        st = self.stats()
        return {
            "kind": "mcap",
            "writer": self.placement,
            "writer_pid": self._link.pid,
            "enqueued": st.enqueued,
            "dropped": st.dropped,
            "records_written": st.records_written,
            "queue_depth": st.queue_depth,
            "files": [str(f) for f in st.files],
            "error": st.error,
            "writer_restarts": st.writer_restarts,
            "lost_with_writer": st.lost_with_writer,
            "drop_runs": self._runs.runs,  # runs of drops begun (each marked in the log)
            "last_writer_failure": self._link.last_failure,
            "writer_silent_s": round(self._link.silent_s(), 3),  # since its last flush
        }

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Write out everything queued so far and flush it to the OS (tests, scenarios)."""
        marker = Flush()
        self._queue_marker(marker)
        self._wake.set()
        return marker.done.wait(timeout_s) and marker.ok

    def _queue_marker(self, marker: object) -> None:
        """Queue a flush or stop marker, counted first (under a lock: these come from any
        thread): the sender walks the items one by one while a marker is counted and not yet
        met (`_take`), so a marker is never sent as an item."""
        with self._marker_lock:
            self._markers += 1
            self._queue.append(marker)

    # ------------------------------------------------------------------ the sender thread

    def _dropped_total(self) -> int:
        return self._dropped + self._link.lost

    def _state(self) -> list[transfer.Packed]:
        """Every key's last accepted input and last refusal, in the order the service met
        them: a restarted writer's Snapshot."""
        return drop_runs.in_order(self._accepted, self._refused)

    def _run(self) -> None:
        link = self._link
        try:
            self._start_error = link.start()
        except Exception as exc:  # e.g. no interpreter to exec, no file descriptors left
            self._start_error = f"{type(exc).__name__}: {exc}"
        self._started.set()
        if self._start_error is not None:
            return
        stopping = False
        while not stopping:
            self._wake.wait(POLL_S)
            self._wake.clear()
            link.restart_if_due()  # a writer lost earlier, once its pause is over
            taken, marked = self._take()
            items: list[Any] = [] if marked else taken  # unmarked: only packed items
            for item in taken if marked else ():
                if isinstance(item, Flush) or item is _STOP:
                    self._markers_met += 1
                if item is _STOP:
                    stopping = True
                    break
                if isinstance(item, Flush):
                    link.send_items(items)
                    items = []
                    link.flush(item)
                    continue
                items.append(item)
            link.send_items(items)
            link.check()
        link.stop()

    def _take(self) -> tuple[list[Any], bool]:
        """Everything queued now, in order, popped without a Python step per item (starmap
        calls `popleft` from C), and whether a flush or stop marker may be among it (one was
        queued and not yet met): then `_run` walks the items one by one."""
        popleft = self._queue.popleft
        items = list(starmap(popleft, repeat((), len(self._queue))))
        return items, self._markers != self._markers_met
