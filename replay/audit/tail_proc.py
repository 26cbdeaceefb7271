"""The second process of an audit: the hash chain, and the re-decisions of the log's tail.

`TailJob` forks a child that runs `run_tail`: the same reader and `LogReplay` over the same
files, feeding every record to the `ChainVerifier`, replaying every input in order, and
re-deciding and comparing only the batches of the log's tail (`replay.split`). It sends its
row checks as it goes, `SEND_ROWS` at a time, and the chain at the end; a thread of the parent
takes them off the pipe at once (the child never waits on a full pipe), and the parent pairs
them with its own logged rows in order while it re-decides the head and runs every check of
the logged data (`replay.audit.pairing`), so neither side holds the whole tail.

A fork, not a spawn: the child inherits the imported core and the cap model already built, so
it starts in milliseconds, where a fresh interpreter spends ~0.7 s importing numpy, scipy and
pydantic before reading a byte. Without fork (not POSIX, other threads running, whose locks a
fork would copy mid-state, or zenoh imported, whose session threads `threading` cannot see)
the audit runs in one process. If the child dies, `finish()` runs the same function here,
skipping the rows already handed over; `TailJob(fork=False)` always does (tests).
"""

from __future__ import annotations

import multiprocessing
import os
import re
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from queue import SimpleQueue
from typing import Any

from replay.audit.chain_check import ChainVerifier, VerifyKeys
from replay.compare import LOGGED_FIELDS, Diff, Recomputed, row_check
from replay.logsession import Core
from replay.reader import LogMessage, LogReader
from replay.recompute import STACK_BATCHES, LogReplay, Visitor
from replay.split import Split

SEND_ROWS = 2048  # tail row checks per message to the first process

# A run of the tail's row checks, in file order: the recomputed cap of each row (None: not
# recomputed), and by index in the run the rows not identical (None: not compared).
RowBatch = tuple[list[float | None], dict[int, Diff | None]]
Send = Callable[[RowBatch], None]


class _Tail(Visitor):
    def __init__(self, chain: ChainVerifier, send: Send) -> None:
        self.chain = chain
        self.send = send
        self.awaiting: list[tuple[Any, Recomputed]] = []
        self.caps: list[float | None] = []
        self.diffs: dict[int, Diff | None] = {}

    def on_file(self, path: Path, reader: LogReader) -> None:
        self.chain.start_file(path.name)

    def on_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        self.chain.feed_chunk(msgs, decode)

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        if rec is not None and rec.pending:  # re-decided with others: checked at on_flushed
            self.awaiting.append((logged, rec))
        else:
            self._check(logged, rec)

    def on_flushed(self) -> None:
        caps = self.caps
        for logged, rec in self.awaiting:
            vals, row = LOGGED_FIELDS(logged), logged.row
            if row < rec.n:
                new = rec.row(row)
                if vals == new:  # reproduced exactly (nearly all rows)
                    caps.append(new[1])
                    continue
            self._check(logged, rec)
        self.awaiting.clear()
        if len(caps) >= SEND_ROWS:
            self.emit()

    def _check(self, logged: Any, rec: Recomputed | None) -> None:
        cap, diff = row_check(logged, LOGGED_FIELDS(logged), rec)
        if diff != {}:
            self.diffs[len(self.caps)] = diff
        self.caps.append(cap)

    def emit(self) -> None:
        if self.caps:
            self.send((self.caps, self.diffs))
            self.caps, self.diffs = [], {}


def run_tail(
    paths: list[str], key: VerifyKeys | bytes | None, split_at_bytes: int, send: Send
) -> ChainVerifier:
    """Every record through the chain; the tail's decisions re-decided and compared, their
    checks handed to `send` in file order."""
    chain = ChainVerifier(key)
    tail = _Tail(chain, send)
    LogReplay(
        [Path(p) for p in paths], split=Split(split_at_bytes, "tail"), stack=STACK_BATCHES
    ).run(tail)
    tail.emit()
    return chain


def _without_first(batches: list[RowBatch], n: int) -> list[RowBatch]:
    """The batches without their first n rows (in file order)."""
    out = []
    for caps, diffs in batches:
        if n >= len(caps):
            n -= len(caps)
            continue
        out.append((caps[n:], {i - n: d for i, d in diffs.items() if i >= n}))
        n = 0
    return out


def _child(
    conn: Connection, paths: list[str], key: VerifyKeys | bytes | None, split_at: int
) -> None:
    try:
        chain = run_tail(paths, key, split_at, lambda batch: conn.send(("rows", batch)))
        conn.send(("done", chain))
    finally:
        conn.close()


_ZENOH_THREAD = re.compile(r"(acc|app|net|rx|tx)-\d+")


def zenoh_runtime_running() -> bool:
    """Whether this process has (or may have) zenoh's runtime threads, which `threading` does
    not see and a fork must not copy ("never fork after opening a session"). They are named
    acc-N, app-N, net-N, rx-N, tx-N and outlive the session; where /proc is missing, having
    imported zenoh counts."""
    if "zenoh" not in sys.modules:
        return False
    try:
        tasks = os.listdir("/proc/self/task")
        names = [Path(f"/proc/self/task/{t}/comm").read_text().strip() for t in tasks]
    except OSError:
        return True
    return any(_ZENOH_THREAD.fullmatch(n) for n in names)


def fork_is_safe() -> bool:
    return (
        threading.active_count() == 1
        and "fork" in multiprocessing.get_all_start_methods()
        and not zenoh_runtime_running()
    )


class TailJob:
    """The tail's checks as they come (`poll`, `wait`) and, at the end, the rest with the chain
    (`finish`). `started`: a child was forked; `runs`: this job does the tail at all (forked,
    or here at `finish` when `fork=False`)."""

    def __init__(
        self,
        paths: list[Path],
        key: VerifyKeys | bytes | None,
        split_at_bytes: int,
        fork: bool = True,
    ) -> None:
        self._args = ([str(p) for p in paths], key, split_at_bytes)
        self._conn: Connection | None = None
        self._proc: Any = None
        self._pump: threading.Thread | None = None
        self._queue: SimpleQueue[tuple[str, Any]] = SimpleQueue()
        self._taken = 0  # rows handed over by poll/wait so far
        self._chain: ChainVerifier | None = None
        self._ended = False  # the child said done, or died
        self.runs = not fork
        self.forked = False  # a child was started (`started`: and is still being waited for)
        if not fork or not fork_is_safe():
            return
        for stream in (sys.stdout, sys.stderr):  # or the child would write their buffers again
            stream.flush()
        try:
            ctx = multiprocessing.get_context("fork")
            recv, send = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=(send, *self._args), daemon=True)
            self._proc.start()
            send.close()
            self._conn = recv
        except OSError:  # no processes here (sandbox limits)
            self._proc = self._conn = None
            return
        self.runs = self.forked = True
        self._pump = threading.Thread(target=self._receive, name="audit-tail", daemon=True)
        self._pump.start()

    @property
    def split_at_bytes(self) -> int:
        return self._args[2]

    @property
    def started(self) -> bool:
        return self._proc is not None

    def _receive(self) -> None:
        conn = self._conn
        assert conn is not None
        try:
            while True:
                kind, payload = conn.recv()
                self._queue.put((kind, payload))
                if kind == "done":
                    return
        except (OSError, EOFError):  # the child died, or was stopped
            self._queue.put(("died", None))

    def _take(self, block: bool) -> RowBatch | None:
        if self._ended or self._pump is None or (not block and self._queue.empty()):
            return None
        kind, payload = self._queue.get()
        if kind == "rows":
            self._taken += len(payload[0])
            return payload
        self._ended = True
        if kind == "done":
            self._chain = payload
        return None

    def poll(self) -> list[RowBatch]:
        """The batches the child has sent so far, without waiting."""
        out = []
        while (batch := self._take(block=False)) is not None:
            out.append(batch)
        return out

    def wait(self) -> RowBatch | None:
        """The next batch, waiting for it; None once the child is done or dead."""
        return self._take(block=True)

    def finish(self) -> tuple[list[RowBatch], ChainVerifier]:
        """Every batch not handed over yet, and the chain. Runs the tail here if no child did
        it to the end (the rows the child handed over are skipped)."""
        rest: list[RowBatch] = []
        while (batch := self._take(block=True)) is not None:
            rest.append(batch)
        self._close()
        if self._chain is not None:
            return rest, self._chain
        here: list[RowBatch] = []
        chain = run_tail(*self._args, here.append)
        return [*rest, *_without_first(here, self._taken)], chain

    def cancel(self) -> None:
        """Stop the child (the parent's own pass failed)."""
        if self._proc is not None:
            self._proc.terminate()
        self._close()

    def _close(self) -> None:
        if self._proc is not None:
            self._proc.join()
        if self._conn is not None:
            self._conn.close()
        if self._pump is not None:
            self._pump.join()
        self._conn = self._proc = self._pump = None
