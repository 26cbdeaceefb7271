"""The head's logged rows of the log's tail, paired in file order with the second process's
checks of them as those arrive (`replay.audit.tail_proc`).

The first process reads every logged row; the second re-decides the tail's. Whichever side is
ahead waits here: a tail row read (its time, drone, logged cap and output speed: 28 bytes)
until its check comes, or a check (8 bytes) until its row is read. A pair is then counted by
`CommandCompliance` exactly as a row checked in this process would be. The first process
waits for checks when `MAX_BACKLOG_ROWS` rows are waiting, so its rows stay bounded whatever
the log's length; the checks the second process runs ahead by are bounded by the split's
balance (both sides are given the same work).
"""

from __future__ import annotations

import math
from array import array
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

from replay.audit.compliance import OUTPUT_TOLERANCE_MPS, CommandCompliance
from replay.audit.tail_proc import RowBatch
from replay.compare import Diff

MAX_BACKLOG_ROWS = 1 << 20  # ~28 MB of waiting rows


class _Row(NamedTuple):
    """What a compliance example names of a logged row."""

    stamp_ns: int
    drone_id: str
    cap_mps: float


@dataclass
class TailPairing:
    command: CommandCompliance
    pushed: int = 0  # tail rows read here
    checked: int = 0  # checks received from the second process
    _stamps: array[int] = field(default_factory=lambda: array("q"))
    _caps: array[float] = field(default_factory=lambda: array("d"))
    _outs: array[float] = field(default_factory=lambda: array("d"))
    _drones: array[int] = field(default_factory=lambda: array("I"))
    _in_run: array[int] = field(default_factory=lambda: array("b"))  # inside a run of drops
    _ids: list[str] = field(default_factory=list)
    _id_index: dict[str, int] = field(default_factory=dict)
    _next: int = 0  # the oldest row waiting
    # checks waiting for their rows: (recomputed caps, rows not recomputed, diffs), and where
    # the first of them starts
    _checks: deque[tuple[array[float], set[int], dict[int, Diff | None]]] = field(
        default_factory=deque
    )
    _first: int = 0

    def push(
        self,
        stamp_ns: int,
        drone_id: str,
        cap_mps: float,
        output_mps: float,
        in_run: bool = False,  # the row lies inside a run of records the recorder dropped
    ) -> None:
        k = self._id_index.get(drone_id)
        if k is None:
            k = self._id_index[drone_id] = len(self._ids)
            self._ids.append(drone_id)
        self._stamps.append(stamp_ns)
        self._caps.append(cap_mps)
        self._outs.append(output_mps)
        self._drones.append(k)
        self._in_run.append(in_run)
        self.pushed += 1

    @property
    def backlog(self) -> int:
        """Rows read here still waiting for their checks."""
        return len(self._stamps) - self._next

    def pair(self, batches: Iterable[RowBatch]) -> None:
        """Checks received: each goes with the oldest row waiting, in order; checks that come
        before their rows are read here wait for them."""
        for rec_caps, diffs in batches:
            self.checked += len(rec_caps)
            # kept compact: NaN where not recomputed (None), those rows listed in `diffs`
            caps = array("d", [math.nan if c is None else c for c in rec_caps])
            nones = {i for i, c in enumerate(rec_caps) if c is None}
            self._checks.append((caps, nones, diffs))
        self._match()

    def _match(self) -> None:
        command, tol = self.command, OUTPUT_TOLERANCE_MPS
        stamps, caps, outs = self._stamps, self._caps, self._outs
        drones, ids = self._drones, self._ids
        while self._checks and self._next < len(stamps):
            rec_caps, nones, diffs = self._checks[0]
            i0 = self._first
            n = min(len(rec_caps) - i0, len(stamps) - self._next)
            clean = clean_in_run = 0
            in_run = self._in_run
            for i in range(i0, i0 + n):
                j = self._next
                self._next = j + 1
                cap, out = caps[j], outs[j]
                rec_cap: float | None = None if i in nones else rec_caps[i]
                diff = diffs.get(i, {}) if diffs else {}
                if diff == {} and rec_cap is not None and out <= min(cap, rec_cap) + tol:
                    clean += 1
                    clean_in_run += in_run[j]
                    continue
                row = _Row(stamps[j], ids[drones[j]], cap)
                command.feed_row(row, cap, rec_cap, diff, out, bool(in_run[j]))
            command.count_clean(clean, clean_in_run)
            self._first = i0 + n
            if self._first == len(rec_caps):
                self._checks.popleft()
                self._first = 0
        if self._next > 65536 and 2 * self._next > len(stamps):  # drop the rows paired
            for column in (stamps, caps, outs, drones, self._in_run):
                del column[: self._next]
            self._next = 0

    @property
    def waiting_checks(self) -> int:
        """Checks received still waiting for their rows."""
        return sum(len(c[0]) for c in self._checks) - self._first

    def mismatch(self) -> str | None:
        """Why the two processes' rows did not pair one for one, if they did not."""
        if not self.backlog and not self.waiting_checks:
            return None
        return (
            f"the second process re-decided {self.checked} rows of the log's tail, this one "
            f"read {self.pushed}: the files changed during the audit"
        )
