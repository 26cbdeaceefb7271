"""`Recorder`: the service's `DecisionSink` that writes the compliance log on its own thread.

The service's loop only enqueues (one deque append per call, no lock, no wake-up): serialization,
hashing, compression and disk I/O all happen on the writer thread, which drains the queue in
bursts every `POLL_S` and yields the interpreter between slices of work so the decision loop
is never held up for long. A full queue drops the record, counts it and never blocks; the
count goes into every checkpoint, so the audit reports it.
"""

from __future__ import annotations

import collections
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from supervisor.core.clock import Clock, SystemClock
from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Pose, Rejected, VelocityCommand
from supervisor.recording import encoding
from supervisor.recording.config import RecorderConfig
from supervisor.recording.session import SessionInfo
from supervisor.recording.writer import LogWriter

_STOP = object()
_FLUSH = object()
POLL_S = 0.05  # the writer looks at the queue this often (it is never woken per record)
_YIELD_EVERY = 64  # items written between two yields of the interpreter


@dataclass(frozen=True)
class RecorderStats:
    enqueued: int
    dropped: int
    records_written: int
    queue_depth: int
    files: tuple[Path, ...]
    error: str | None


class Recorder:
    def __init__(
        self,
        config: RecorderConfig,
        session: SessionInfo,
        clock: Clock | None = None,
        monotonic_s: Callable[[], float] = time.monotonic,
        session_id: str | None = None,
    ) -> None:
        self.config = config
        self._clock = clock or SystemClock()
        self._mono = monotonic_s
        self._queue: collections.deque[Any] = collections.deque()
        self._max = config.queue_max_records
        self._wake = threading.Event()
        self._enqueued = 0
        self._dropped = 0  # written by the service's thread only
        self._lost_after_error = 0  # written by the writer thread only
        self._batch_seq = 0
        self._error: str | None = None
        self._closed = False
        self._fleet_index = {d: i for i, d in enumerate(session.drone_ids)}
        start_ns = self._clock.now_ns()
        self._writer = LogWriter(
            config, session, session_id or uuid.uuid4().hex, start_ns, config.load_signing_key()
        )
        self._writer.open_next(start_ns)
        self._flushed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fleetsafe-recorder", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ the sink (hot path)

    def _put(self, item: Any) -> None:
        if len(self._queue) >= self._max or self._closed:
            self._dropped += 1
        else:
            self._queue.append(item)  # deque.append is atomic: no lock
            self._enqueued += 1

    def on_input(self, kind: str, key: str, recv_ns: int, value: Any) -> None:
        self._put((kind, key, recv_ns, value))

    def on_decisions(self, batch: DecisionBatch, drone_indices: Sequence[int]) -> None:
        self._batch_seq += 1
        if len(drone_indices):
            self._put((batch, tuple(drone_indices), self._batch_seq))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._queue.append(_STOP)
        self._wake.set()
        self._thread.join()

    # ------------------------------------------------------------------ for the service

    def stats(self) -> RecorderStats:
        return RecorderStats(
            enqueued=self._enqueued,
            dropped=self._dropped + self._lost_after_error,
            records_written=self._writer.records_written,
            queue_depth=len(self._queue),
            files=tuple(self._writer.files),
            error=self._error,
        )

    def health(self) -> dict[str, object]:
        st = self.stats()
        return {
            "kind": "mcap",
            "enqueued": st.enqueued,
            "dropped": st.dropped,
            "records_written": st.records_written,
            "queue_depth": st.queue_depth,
            "files": [str(f) for f in st.files],
            "error": st.error,
        }

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Write out everything queued so far and flush it to the OS (tests, scenarios)."""
        self._flushed.clear()
        self._queue.append(_FLUSH)
        self._wake.set()
        return self._flushed.wait(timeout_s)

    # ------------------------------------------------------------------ writer thread

    def _encode(self, item: Any) -> list[encoding.Record]:
        if isinstance(item[0], DecisionBatch):
            batch, rows, seq = item
            return encoding.encode_decisions(batch, rows, seq, self._fleet_index)
        kind, key, recv_ns, value = item
        if isinstance(value, Pose):
            return [encoding.encode_pose(value, recv_ns, key)]
        if isinstance(value, VelocityCommand):
            return [encoding.encode_command(value, recv_ns, key)]
        if isinstance(value, Detections):
            return [encoding.encode_detections(value, recv_ns, key)]
        if isinstance(value, Rejected):
            return [encoding.encode_rejected(kind, value, recv_ns)]
        raise TypeError(f"cannot record {type(value).__name__}")

    def _write(self, item: Any) -> None:
        if self._error is not None:
            self._lost_after_error += 1
            return
        try:
            for rec in self._encode(item):
                self._writer.write(rec)
        except Exception as exc:  # a disk or encoding error must not kill the thread silently
            self._error = f"{type(exc).__name__}: {exc}"

    def _flush(self) -> None:
        if self._error is not None:
            return
        try:
            now = self._clock.now_ns()
            self._writer.flush(now, self._dropped)
            self._writer.maybe_rotate(now, self._dropped)
        except Exception as exc:
            self._error = f"{type(exc).__name__}: {exc}"

    def _drain(self) -> bool:
        """Write everything queued; True once the stop marker is reached."""
        n = 0
        while self._queue:
            item = self._queue.popleft()
            if item is _STOP:
                return True
            if item is _FLUSH:
                self._flush()
                self._flushed.set()
            else:
                self._write(item)
            n += 1
            if n % _YIELD_EVERY == 0:
                time.sleep(0)  # let the decision loop take the interpreter
        return False

    def _run(self) -> None:
        interval = self.config.flush_interval_s
        deadline = self._mono() + interval
        while True:
            self._wake.wait(min(POLL_S, max(0.0, deadline - self._mono())))
            self._wake.clear()
            if self._drain():
                break
            if self._mono() >= deadline:
                self._flush()
                deadline = self._mono() + interval
        try:
            self._writer.close(self._clock.now_ns(), self._dropped)
        except Exception as exc:
            self._error = f"{type(exc).__name__}: {exc}"
        self._flushed.set()
