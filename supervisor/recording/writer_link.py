"""The recorder's end of its writer: start it, hand it items and flushes, read its replies,
and replace it when it dies or its disk refuses its writes.

Everything here runs on the recorder's sender thread (`Recorder._run`), except the counters
and the last report, which the service reads for its status. The writer is a process of its
own (`python -m supervisor.recording.writer_loop`, exec'd, never forked; a socket pair between
the two) or a thread of this process (`placement`).

A writer that is lost (its pipe closes, its process exits, it does not answer a flush, or it
reports that its disk failed) is replaced: what it took is counted (everything sent since its
last flushed checkpoint, plus sends that failed), and the next writer continues the session in
the next file, linked to the dead writer's last checkpoint, with a Snapshot of the input state
(`state()`) and a `RecorderGap` naming the loss. One lost within RESTART_QUIET_S of its restart
(a crash loop, a disk still full) is restarted after a pause that doubles from RESTART_PAUSE_S
up to RESTART_PAUSE_MAX_S; what comes meanwhile is counted as lost. It never gives up: a disk
that fills and then has room again is recorded on again. After each restart `on_restart()`
asks the decision thread for a resync of every key (`drop_runs`).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import pickle
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Literal

from supervisor.core.clock import Clock
from supervisor.recording import transfer, writer_loop
from supervisor.recording.config import RecorderConfig
from supervisor.recording.session import SessionInfo

Placement = Literal["process", "thread"]
START_TIMEOUT_S = 60.0  # a writer that has not opened its first file by then has failed
REPLY_TIMEOUT_S = 30.0  # a flush or a close answered within this, or the writer is lost
RESTART_QUIET_S = 30.0
RESTART_PAUSE_S = 1.0
RESTART_PAUSE_MAX_S = 30.0


class Flush:
    """A flush marker: set when the writer has flushed what was queued before it (`ok`), or
    when it cannot (no writer, or it was lost: not `ok`)."""

    def __init__(self) -> None:
        self.done = threading.Event()
        self.ok = False


@dataclass(frozen=True)
class _Down:
    """A writer lost and not yet replaced: where its successor continues the session."""

    file_seq: int
    prev_hash: bytes
    prev_file: str
    lost_base: int  # `WriterLink.lost` when the dead writer started
    since_ns: int  # its last flushed checkpoint
    why: str


class WriterLink:
    def __init__(
        self,
        config: RecorderConfig,
        session: SessionInfo,
        session_id: str,
        placement: Placement,
        clock: Clock,
        monotonic_s: Callable[[], float],
        state: Callable[[], list[transfer.Packed]],
        queue_dropped: Callable[[], int],
        on_restart: Callable[[], None],
    ) -> None:
        self.config, self.session, self.session_id = config, session, session_id
        self.placement = placement
        self._clock, self._mono = clock, monotonic_s
        self._state, self._queue_dropped, self._on_restart = state, queue_dropped, on_restart
        self.session_start_ns = clock.now_ns()
        # the writer's last report: (items flushed, records, files, head, file seq, error)
        self.progress: tuple[Any, ...] = (0, 0, [], b"", 0, None)
        self.files: list[str] = []
        self.lost = 0  # items lost with writers, or sent while there was none
        self.restarts = 0
        self.last_failure: str | None = None  # why the last writer was lost, kept after
        self.closed = False  # the writer answered the stop
        self.answered_at = monotonic_s()  # the writer's last flush answered (or its start)
        self._conn: Connection | None = None
        self._proc: Any = None
        self._sent = 0  # items handed to the current writer
        self._flush_ns = self.session_start_ns  # the current writer's last flushed checkpoint
        self._pending: dict[int, Flush] = {}
        self._token = 0
        self._down: _Down | None = None
        self._retry_at = 0.0
        self._pause_s = 0.0
        self._restarted_at = -math.inf
        self._lost_base = 0  # `lost` when the current writer started

    @property
    def pid(self) -> int | None:
        return getattr(self._proc, "pid", None)

    def dropped_total(self) -> int:
        return self._queue_dropped() + self.lost

    def silent_s(self) -> float:
        """How long since the writer last reported a flush: it flushes every
        `flush_interval_s`, so much longer says it hangs (a disk that blocks its writes; the
        queue then fills and drops, counted) or that no writer runs."""
        return max(0.0, self._mono() - self.answered_at)

    # ------------------------------------------------------------------ what the sender does

    def start(self, resume: writer_loop.Resume | None = None) -> str | None:
        """Start a writer and wait for its first file; None, or why it failed."""
        start_ns = self.session_start_ns if resume is None else self._clock.now_ns()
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
            args = (self.config.model_dump_json(), self.session, self.session_id, start_ns, resume)
            mine.send_bytes(pickle.dumps(args))
        else:
            mine, theirs_conn = multiprocessing.Pipe(duplex=True)
            targs = (theirs_conn, self.config, self.session, self.session_id, start_ns, resume)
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
        self.answered_at = self._mono()
        self.files.append(reply[1])
        return None

    def send_items(self, items: list[Any]) -> None:
        if not items:
            return
        if self._conn is None:  # no writer now (restarting after a pause): counted as lost
            self.lost += len(items)
            return
        if not self._send(("I", self._clock.now_ns(), self.dropped_total(), items), len(items)):
            self._replace("the writer's pipe closed")

    def flush(self, marker: Flush) -> None:
        """Have the writer flush everything sent before `marker`, and wait for its answer."""
        if self._conn is None:  # no writer now: nothing can be flushed
            marker.done.set()
            return
        self._token += 1
        token = self._token
        self._pending[token] = marker
        now = self._clock.now_ns()
        if not self._send(("F", now, self.dropped_total(), token)) or not self._read_replies(
            lambda: token not in self._pending
        ):
            self._pending.pop(token, None)
            marker.done.set()  # the writer is lost; the flush cannot happen
            self._replace("the writer did not answer a flush")

    def check(self) -> None:
        """After each pass: the writer's replies read, and a lost writer replaced."""
        if self._conn is not None and not self._read_replies():
            self._replace("the writer's pipe closed")
        elif self._conn is not None and not self._alive():
            self._replace("the writer process exited")

    def restart_if_due(self) -> None:
        """Start the writer that continues the session, if one was lost and its pause is over;
        its RecorderGap counts every item lost since the dead writer started, those sent while
        no writer ran included."""
        d = self._down
        if d is None or self._conn is not None or self._mono() < self._retry_at:
            return
        resume = writer_loop.Resume(
            self.session_start_ns, d.file_seq, d.prev_hash, d.prev_file, self.lost - d.lost_base,
            d.since_ns, d.why, self._state(),
        )  # fmt: skip
        error = self.start(resume)
        p = self.progress
        if error is not None:
            self._pause_s = min(max(RESTART_PAUSE_S, 2 * self._pause_s), RESTART_PAUSE_MAX_S)
            self._retry_at = self._mono() + self._pause_s
            self.progress = (*p[:5], f"writer could not restart: {error} (next try in "
                                     f"{self._pause_s:.0f} s; {d.why})")  # fmt: skip
            return
        self._down = None
        self._lost_base = self.lost
        self.restarts += 1
        self._restarted_at = self._mono()
        self.progress = (*p[:5], None)
        self._on_restart()

    def stop(self) -> None:
        """Close the log (the writer's final checkpoint) and end the writer."""
        stop = ("S", self._clock.now_ns(), self.dropped_total())
        if self._send(stop) and not self._read_replies(lambda: self.closed):
            self.lost += max(0, self._sent - int(self.progress[0]))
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

    # ------------------------------------------------------------------ the writer's side

    def _on_reply(self, msg: Any) -> None:
        tag = msg[0]
        if tag in ("flushed", "closed"):
            self.closed = tag == "closed"
            self.progress = msg[-1]
            self.files = list(dict.fromkeys([*self.files, *msg[-1][2]]))
            self._flush_ns = self._clock.now_ns()
            self.answered_at = self._mono()
            if tag == "flushed" and isinstance(msg[1], int):
                marker = self._pending.pop(msg[1])
                marker.ok = True
                marker.done.set()
        elif tag == "failed":  # its disk failed; the end of its pipe follows
            self.progress = msg[-1]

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
            self.lost += n_items
            return False
        try:
            self._conn.send_bytes(transfer.dumps(message))
        except (OSError, ValueError):
            self.lost += n_items
            return False
        self._sent += n_items
        return True

    def _alive(self) -> bool:
        if isinstance(self._proc, subprocess.Popen):
            return self._proc.poll() is None
        return self._proc is None or bool(self._proc.is_alive())

    def _replace(self, reason: str) -> None:
        """The writer died, or its disk failed: count what it took and start the next one,
        now or after a pause (RESTART_PAUSE_S)."""
        if self._conn is not None:
            with contextlib.suppress(Exception):  # what it said before it went: why, how far
                self._read_replies()
        p = self.progress
        self.lost += max(0, self._sent - int(p[0]))
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        code = self._reap()
        if p[5]:  # the writer said why: its disk
            reason = f"the writer failed: {p[5]}"
        why = f"{reason} (exit code {code})" if code is not None else reason
        self.last_failure = why
        prev_file = Path(self.files[-1]).name if self.files else ""
        self._down = _Down(int(p[4]), bytes(p[3]), prev_file, self._lost_base, self._flush_ns, why)
        now = self._mono()
        quiet = now - self._restarted_at >= RESTART_QUIET_S
        self._pause_s = 0.0 if quiet else min(max(RESTART_PAUSE_S, 2 * self._pause_s),
                                              RESTART_PAUSE_MAX_S)  # fmt: skip
        self._retry_at = now + self._pause_s
        self.restart_if_due()

    def _reap(self) -> int | None:
        """The replaced writer process's exit code, reaped; one still running (hung: it did
        not answer, or its pipe closed under it) is killed first, so that no writer goes on
        writing the session beside its successor. None for a writer thread."""
        if not isinstance(self._proc, subprocess.Popen):
            return None
        code = self._proc.poll()
        if code is None:
            self._proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._proc.wait(REPLY_TIMEOUT_S)
            return None  # killed here: the code would be ours, not the writer's
        return code
