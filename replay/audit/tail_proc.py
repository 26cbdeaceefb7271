"""The second process of an audit: the hash chain, and the re-decisions of the log's tail.

`TailJob` forks a child that runs `run_tail`: the same reader and `LogReplay` over the same
files, feeding every record to the `ChainVerifier`, replaying every input in order, and
re-deciding and comparing only the batches of the log's tail (`replay.split`). The parent
meanwhile re-decides the head and runs every check of the logged data, then pairs the tail's
row checks with its own logged rows, in order. A fork, not a spawn: the child inherits the
imported core and the cap model already built, so it starts in milliseconds, where a fresh
interpreter spends ~0.7 s importing numpy, scipy and pydantic before reading a byte. Without
fork (not POSIX, other threads running, whose locks a fork would copy mid-state, or zenoh
imported, whose session threads `threading` cannot see) the audit runs in one process; if the
child dies, `result()` runs the same function inline.
"""

from __future__ import annotations

import multiprocessing
import os
import re
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from replay.audit.chain_check import ChainVerifier
from replay.compare import LOGGED_FIELDS, Diff, Recomputed, RowCheck, row_check
from replay.logsession import Core
from replay.reader import LogMessage, LogReader
from replay.recompute import LogReplay, Visitor
from replay.split import Split

# Logged batches re-decided per vectorized call (`decide_instants`), in both processes: 50
# 20-drone batches take ~90 µs each stacked, ~300 µs one at a time (`fleetsafe bench audit`).
STACK_BATCHES = 50


@dataclass
class TailResult:
    chain: ChainVerifier
    rec_caps: list[float | None] = field(default_factory=list)  # per tail decision, in order
    diffs: dict[int, Diff | None] = field(default_factory=dict)  # the rows not identical

    def __len__(self) -> int:
        return len(self.rec_caps)

    def checks(self) -> Iterator[RowCheck]:
        diffs = self.diffs
        for i, cap in enumerate(self.rec_caps):
            yield cap, diffs.get(i, {})


class _Tail(Visitor):
    def __init__(self, result: TailResult) -> None:
        self.result = result
        self.awaiting: list[tuple[Any, Recomputed]] = []
        self.chain = result.chain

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
        caps = self.result.rec_caps
        for logged, rec in self.awaiting:
            vals, row = LOGGED_FIELDS(logged), logged.row
            if row < rec.n:
                new = rec.row(row)
                if vals == new:  # reproduced exactly (nearly all rows)
                    caps.append(new[1])
                    continue
            self._check(logged, rec)
        self.awaiting.clear()

    def _check(self, logged: Any, rec: Recomputed | None) -> None:
        r = self.result
        cap, diff = row_check(logged, LOGGED_FIELDS(logged), rec)
        if diff != {}:
            r.diffs[len(r.rec_caps)] = diff
        r.rec_caps.append(cap)


def run_tail(paths: list[str], key: bytes | None, split_at_bytes: int) -> TailResult:
    """Every record through the chain; the tail's decisions re-decided and compared."""
    result = TailResult(ChainVerifier(key))
    LogReplay(
        [Path(p) for p in paths], split=Split(split_at_bytes, "tail"), stack=STACK_BATCHES
    ).run(_Tail(result))
    return result


def _child(conn: Connection, paths: list[str], key: bytes | None, split_at: int) -> None:
    try:
        conn.send(run_tail(paths, key, split_at))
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


class TailJob:
    """Started at construction when a fork is safe (`started`); `result()` at the end."""

    def __init__(self, paths: list[Path], key: bytes | None, split_at_bytes: int) -> None:
        self._args = ([str(p) for p in paths], key, split_at_bytes)
        self._conn: Connection | None = None
        self._proc: Any = None
        if (
            threading.active_count() != 1
            or "fork" not in multiprocessing.get_all_start_methods()
            or zenoh_runtime_running()
        ):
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

    @property
    def split_at_bytes(self) -> int:
        return self._args[2]

    @property
    def started(self) -> bool:
        return self._proc is not None

    def cancel(self) -> None:
        """Stop the child (the parent's own pass failed)."""
        if self._proc is not None:
            self._proc.terminate()
            self._proc.join()
        if self._conn is not None:
            self._conn.close()
        self._conn = self._proc = None

    def result(self) -> TailResult:
        try:
            if self._conn is not None:
                got = self._conn.recv()
                if isinstance(got, TailResult):
                    return got
        except (OSError, EOFError):  # the child died: do its part here
            pass
        finally:
            if self._conn is not None:
                self._conn.close()
            if self._proc is not None:
                self._proc.join()
            self._conn = self._proc = None
        return run_tail(*self._args)
