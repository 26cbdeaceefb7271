"""`Recorder`: the service's `DecisionSink` that writes the compliance log elsewhere.

The decision loop packs each item into plain values (`transfer`) and enqueues it (one deque
append per call, no lock, no wake-up). A sender thread takes what was queued every `POLL_S`
and hands it, as one message, to the writer (`writer_loop.serve`), which encodes, hash-chains,
compresses and writes.
Where the writer runs is the `placement`:

- "process" (what `fleetsafe run` uses): a writer process of its own (`python -m
  supervisor.recording.writer_loop`, exec'd, never forked; a socket pair between the two).
  The log's encoding then never holds the decision process's interpreter; the decision
  process pays for packing and one socket write per message. If the writer dies, the sender
  counts what it took (everything since its last flushed checkpoint, plus what could not be
  sent), starts a new writer that continues the session in the next file with a
  `RecorderGap` record naming the loss, and the service keeps serving throughout.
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
import contextlib
import math
import multiprocessing
import os
import pickle
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import repeat, starmap
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Literal

from supervisor.core.clock import Clock, SystemClock
from supervisor.core.decision import DecisionBatch
from supervisor.recording import drop_runs, transfer, writer_loop
from supervisor.recording.config import RecorderConfig
from supervisor.recording.session import SessionInfo

Placement = Literal["process", "thread"]
POLL_S = 0.01  # the sender packs and sends what was queued this often
START_TIMEOUT_S = 60.0  # a writer that has not opened its first file by then has failed
REPLY_TIMEOUT_S = 30.0  # a flush or a close answered within this, or the writer is lost
# A writer that dies within RESTART_QUIET_S of its last restart (a crash loop, a disk still
# full) is restarted after a pause that doubles from RESTART_PAUSE_S up to RESTART_PAUSE_MAX_S;
# what is queued meanwhile is counted as lost. One that dies after a quiet spell is restarted
# at once. The recorder never gives up: a disk that fills and then has room again is recorded
# on again, in the next file.
RESTART_QUIET_S = 30.0
RESTART_PAUSE_S = 1.0
RESTART_PAUSE_MAX_S = 30.0
_STOP = object()


class RecorderError(ValueError):
    """The recorder could not start: its writer failed to open the log."""


@dataclass(frozen=True)
class _Down:
    """A writer lost and not yet replaced: where its successor continues the session."""

    file_seq: int
    prev_hash: bytes
    prev_file: str
    lost_base: int  # the recorder's lost count when the dead writer started
    since_ns: int  # its last flushed checkpoint
    why: str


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


class _Flush:
    def __init__(self) -> None:
        self.done = threading.Event()
        self.ok = False  # the writer flushed (not: no writer, or it was lost)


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
        self._lost = 0  # written by the sender thread only
        self._restarts = 0
        # a writer lost and not yet replaced: what the next one's RecorderGap will say, and
        # when to try to start it (`_replace_writer`, `_restart`)
        self._down: _Down | None = None
        self._retry_at = 0.0
        self._pause_s = 0.0
        self._restarted_at = -math.inf
        self._last_failure: str | None = None  # why the last writer was lost, kept after
        self._lost_base = 0  # `_lost` when the current writer started
        self._batch_seq = 0
        self._closed = False
        self._fleet_index = {d: i for i, d in enumerate(session.drone_ids)}
        self._wake = threading.Event()
        self._started = threading.Event()
        self._start_error: str | None = None
        # the writer's last report: (items flushed, records, files, head, file seq, error)
        self._progress: tuple[Any, ...] = (0, 0, [], b"", 0, None)
        self._sent = 0  # items handed to the current writer
        self._session_start_ns = self._clock.now_ns()
        self._flush_ns = self._session_start_ns  # the current writer's last flushed checkpoint
        self._conn: Connection | None = None
        self._proc: Any = None
        self._files: list[str] = []
        self._pending_flush: dict[int, _Flush] = {}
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
        self._writer_closed = False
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
        p = self._progress
        return RecorderStats(
            enqueued=self._enqueued,
            dropped=self._dropped + self._lost,
            records_written=int(p[1]),
            queue_depth=len(self._queue),
            files=tuple(Path(f) for f in self._files),
            error=p[5],
            writer_restarts=self._restarts,
            lost_with_writer=self._lost,
        )

    def health(self) -> dict[str, object]:
        st = self.stats()
        return {
            "kind": "mcap",
            "writer": self.placement,
            "writer_pid": getattr(self._proc, "pid", None),
            "enqueued": st.enqueued,
            "dropped": st.dropped,
            "records_written": st.records_written,
            "queue_depth": st.queue_depth,
            "files": [str(f) for f in st.files],
            "error": st.error,
            "writer_restarts": st.writer_restarts,
            "lost_with_writer": st.lost_with_writer,
            "drop_runs": self._runs.runs,  # runs of drops begun (each marked in the log)
            "last_writer_failure": self._last_failure,
        }

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Write out everything queued so far and flush it to the OS (tests, scenarios)."""
        marker = _Flush()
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
        return self._dropped + self._lost

    def _start_writer(self, resume: writer_loop.Resume | None) -> str | None:
        """Start a writer and wait for its first file; None, or why it failed."""
        start_ns = self._session_start_ns if resume is None else self._clock.now_ns()
        proc: Any
        if self.placement == "process":
            ours, theirs = socket.socketpair()
            try:  # exec'd, never forked: zenoh may be running; the child imports no __main__
                proc = subprocess.Popen(
                    [sys.executable, "-m", "supervisor.recording.writer_loop",
                     str(theirs.fileno()), str(os.getpid())],
                    pass_fds=(theirs.fileno(),),
                    stdin=subprocess.DEVNULL,
                )  # fmt: skip
            finally:
                theirs.close()
            mine = Connection(ours.detach())
            args = (self.config.model_dump_json(), self._session, self.session_id, start_ns, resume)
            mine.send_bytes(pickle.dumps(args))
        else:
            mine, theirs_conn = multiprocessing.Pipe(duplex=True)
            targs = (theirs_conn, self.config, self._session, self.session_id, start_ns, resume)
            proc = threading.Thread(target=writer_loop.serve, args=targs, daemon=True)
            proc.start()
        try:
            ok = mine.poll(START_TIMEOUT_S)
            reply = transfer.loads(mine.recv_bytes()) if ok else ("failed", "no answer")
        except (EOFError, OSError) as exc:
            reply = ("failed", f"the writer exited while starting ({exc or type(exc).__name__})")
        if reply[0] != "ready":
            mine.close()
            return str(reply[1])
        self._conn, self._proc, self._sent = mine, proc, 0
        self._flush_ns = start_ns
        self._files.append(reply[1])
        return None

    def _on_reply(self, msg: Any) -> None:
        tag = msg[0]
        if tag in ("flushed", "closed"):
            self._writer_closed = tag == "closed"
            self._progress = msg[-1]
            self._files = list(dict.fromkeys([*self._files, *msg[-1][2]]))
            self._flush_ns = self._clock.now_ns()
            if tag == "flushed" and isinstance(msg[1], int):
                marker = self._pending_flush.pop(msg[1])
                marker.ok = True
                marker.done.set()
        elif tag == "failed":  # its disk failed; the end of its pipe follows
            self._progress = msg[-1]

    def _read_replies(self, until: Callable[[], bool] | None = None) -> bool:
        """Handle the writer's replies; with `until`, wait for it (False: the writer is lost)."""
        assert self._conn is not None
        deadline = self._mono() + REPLY_TIMEOUT_S
        try:
            while True:
                if until is not None and until():
                    return True
                wait = max(0.0, deadline - self._mono()) if until is not None else 0.0
                if not self._conn.poll(wait):
                    return until is None
                self._on_reply(transfer.loads(self._conn.recv_bytes()))
        except (EOFError, OSError):
            return False

    def _send(self, message: Any, n_items: int = 0) -> bool:
        if self._conn is None:
            self._lost += n_items
            return False
        try:
            self._conn.send_bytes(transfer.dumps(message))
        except (OSError, ValueError):
            self._lost += n_items
            return False
        self._sent += n_items
        return True

    def _writer_alive(self) -> bool:
        if self._conn is None:
            return False
        if isinstance(self._proc, subprocess.Popen):
            return self._proc.poll() is None
        return self._proc is None or bool(self._proc.is_alive())

    def _replace_writer(self, reason: str) -> None:
        """The writer died, or its disk failed: count what it took and start the next one,
        now or after a pause (RESTART_PAUSE_S)."""
        if self._conn is not None:
            with contextlib.suppress(Exception):  # what it said before it went: why, how far
                self._read_replies()
        p = self._progress
        lost = max(0, self._sent - int(p[0]))
        self._lost += lost
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        code = self._reap()
        if p[5]:  # the writer said why: its disk
            reason = f"the writer failed: {p[5]}"
        why = f"{reason} (exit code {code})" if code is not None else reason
        self._last_failure = why
        prev_file = Path(self._files[-1]).name if self._files else ""
        self._down = _Down(int(p[4]), bytes(p[3]), prev_file, self._lost_base, self._flush_ns,
                           why)  # fmt: skip
        now = self._mono()
        quiet = now - self._restarted_at >= RESTART_QUIET_S
        self._pause_s = 0.0 if quiet else min(max(RESTART_PAUSE_S, 2 * self._pause_s),
                                              RESTART_PAUSE_MAX_S)  # fmt: skip
        self._retry_at = now + self._pause_s
        self._restart()

    def _restart(self) -> None:
        """Start the writer that continues the session, if it is time (`_down`, `_retry_at`);
        its RecorderGap counts every item lost since the dead writer's last checkpoint, those
        queued while no writer ran included."""
        d = self._down
        if d is None or self._conn is not None or self._mono() < self._retry_at:
            return
        # the decision thread writes these dicts: each is copied in one C call (list.extend)
        observed = [*self._accepted.values(), *self._refused.values()]
        state = [packed for _, packed in sorted(observed, key=lambda e: e[0])]
        # since the dead writer started: what it took, sends that failed, what came meanwhile
        lost = self._lost - d.lost_base
        resume = writer_loop.Resume(self._session_start_ns, d.file_seq, d.prev_hash, d.prev_file,
                                    lost, d.since_ns, d.why, state)  # fmt: skip
        error = self._start_writer(resume)
        p = self._progress
        if error is not None:
            self._pause_s = min(max(RESTART_PAUSE_S, 2 * self._pause_s), RESTART_PAUSE_MAX_S)
            self._retry_at = self._mono() + self._pause_s
            self._progress = (*p[:5], f"writer could not restart: {error} (next try in "
                                      f"{self._pause_s:.0f} s; {d.why})")  # fmt: skip
            return
        self._down = None
        self._lost_base = self._lost
        self._restarts += 1
        self._restarted_at = self._mono()
        self._progress = (*p[:5], None)
        self._request_resync()

    def _reap(self) -> int | None:
        """The replaced writer process's exit code, reaped; one still running (hung: it did
        not answer, or its pipe closed under it) is killed first, so that no writer goes on
        writing the session beside its successor. None for a writer thread."""
        if not isinstance(self._proc, subprocess.Popen):
            return None
        code = self._proc.poll()
        if code is None:
            self._proc.kill()
            try:
                self._proc.wait(REPLY_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                return None
            return None  # killed here: the code would be ours, not the writer's
        return code

    def _run(self) -> None:
        try:
            self._start_error = self._start_writer(None)
        except Exception as exc:  # e.g. no interpreter to exec, no file descriptors left
            self._start_error = f"{type(exc).__name__}: {exc}"
        self._started.set()
        if self._start_error is not None:
            return
        token = 0
        stopping = False
        while not stopping:
            self._wake.wait(POLL_S)
            self._wake.clear()
            self._restart()  # a writer lost earlier, once its pause is over
            taken, marked = self._take()
            items: list[Any] = [] if marked else taken  # unmarked: only packed items
            for item in taken if marked else ():
                if isinstance(item, _Flush) or item is _STOP:
                    self._markers_met += 1
                if item is _STOP:
                    stopping = True
                    break
                if isinstance(item, _Flush):
                    self._send_items(items)
                    items = []
                    if self._conn is None:  # no writer now: nothing can be flushed
                        item.done.set()
                        continue
                    token += 1
                    self._pending_flush[token] = item
                    now = self._clock.now_ns()
                    answered = self._answered(token)
                    if not self._send(("F", now, self._dropped_total(), token)) or not (
                        self._read_replies(answered)
                    ):
                        self._pending_flush.pop(token, None)
                        item.done.set()  # the writer is lost; the flush cannot happen
                        self._replace_writer("the writer did not answer a flush")
                    continue
                items.append(item)
            self._send_items(items)
            if self._conn is not None and not self._read_replies():
                self._replace_writer("the writer's pipe closed")
            elif not self._writer_alive() and self._conn is not None:
                self._replace_writer("the writer process exited")
        stop = ("S", self._clock.now_ns(), self._dropped_total())
        if self._send(stop) and not self._read_replies(lambda: self._writer_closed):
            self._lost += max(0, self._sent - int(self._progress[0]))
        with contextlib.suppress(Exception):
            if self._conn is not None:
                self._conn.close()
        if isinstance(self._proc, subprocess.Popen):
            try:
                self._proc.wait(REPLY_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        elif self._proc is not None:
            self._proc.join(REPLY_TIMEOUT_S)

    def _answered(self, token: int) -> Callable[[], bool]:
        return lambda: token not in self._pending_flush

    def _take(self) -> tuple[list[Any], bool]:
        """Everything queued now, in order, popped without a Python step per item (starmap
        calls `popleft` from C), and whether a flush or stop marker may be among it (one was
        queued and not yet met): then `_run` walks the items one by one."""
        popleft = self._queue.popleft
        items = list(starmap(popleft, repeat((), len(self._queue))))
        return items, self._markers != self._markers_met

    def _send_items(self, items: list[Any]) -> None:
        if not items:
            return
        if self._conn is None:  # no writer now (restarting after a pause): counted as lost
            self._lost += len(items)
            return
        if not self._send(("I", self._clock.now_ns(), self._dropped_total(), items), len(items)):
            self._replace_writer("the writer's pipe closed")
