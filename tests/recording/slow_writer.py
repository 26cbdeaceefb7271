"""A log writer slowed to 2 ms a record, so that a recorder fed faster fills its queue."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

from supervisor.recording.writer import LogWriter


def slow_writer(monkeypatch: pytest.MonkeyPatch) -> Callable[[], None]:
    """Slow every `LogWriter.write` to 2 ms; returns what puts the writer's speed back."""
    real_write = LogWriter.write

    def slow_write(self: LogWriter, record: tuple) -> None:
        time.sleep(0.002)
        real_write(self, record)

    monkeypatch.setattr(LogWriter, "write", slow_write)
    return lambda: monkeypatch.setattr(LogWriter, "write", real_write)
