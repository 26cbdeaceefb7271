"""`logged_decisions(paths)`: every logged decision row of a log, in file order, whichever
decision record format it was written in (`Decision` per row, or `Decisions` per batch).

For tests and tools that read what was decided without re-deciding it: each row is a decoded
`Decision` message (the log's own schema for per-drone records; this package's for rows spelled
from a `Decisions` record, field for field the same). Truncation tolerant like `LogReader`; a
record that does not decode is skipped and counted in `undecodable`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from replay.decode import decoded_records
from supervisor.recording import decision_columns


@dataclass
class DecisionCount:
    undecodable: int = 0


def logged_decisions(paths: Sequence[Path], count: DecisionCount | None = None) -> Iterator[Any]:
    def undecodable() -> None:
        if count is not None:
            count.undecodable += 1

    for name, m in decoded_records(paths, ("Decision", "Decisions"), undecodable):
        if name == "Decision":
            yield m
            continue
        try:
            rows = decision_columns.rows(m)
        except decision_columns.ColumnsError:
            undecodable()
            continue
        yield from rows
