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

from google.protobuf.message import DecodeError

from replay.decode import SchemaDecoder
from replay.reader import LogReader
from supervisor.recording import decision_columns


@dataclass
class DecisionCount:
    undecodable: int = 0


def logged_decisions(paths: Sequence[Path], count: DecisionCount | None = None) -> Iterator[Any]:
    decoder = SchemaDecoder()
    for path in paths:
        with open(path, "rb") as f:
            reader = LogReader(f)
            for msg in reader.messages():
                name = msg.schema.rsplit(".", 1)[-1]
                if name not in ("Decision", "Decisions"):
                    continue
                try:
                    m = decoder.decode(msg.schema, msg.data, reader.schema_data)
                    rows = decision_columns.rows(m) if name == "Decisions" else [m]
                except (DecodeError, decision_columns.ColumnsError):
                    if count is not None:
                        count.undecodable += 1
                    continue
                yield from rows
