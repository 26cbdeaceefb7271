"""A log's decisions as recorded, row by row: (drone id, stamp ns) -> the compared fields."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from replay.compare import LOGGED_FIELDS
from replay.logsession import Core
from replay.recompute import LogReplay, Recomputed, Visitor
from supervisor.arguments import UsageError


class _Rows(Visitor):
    def __init__(self) -> None:
        self.rows: dict[tuple[str, int], tuple[Any, ...]] = {}

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        self.rows[(logged.drone_id, int(logged.stamp_ns))] = LOGGED_FIELDS(logged)


def read_logged_rows(paths: list[Path]) -> dict[tuple[str, int], tuple[Any, ...]]:
    for p in paths:
        if not p.is_file():
            raise UsageError(f"{p}: no such log")
    v = _Rows()
    LogReplay(paths, redecide=False).run(v)
    return v.rows
