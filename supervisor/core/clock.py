"""Clocks are injected: the core takes `now_ns`; the edges get it from one of these."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int: ...


class SystemClock:
    """Wall time in ns since the Unix epoch: comparable with stamps from other hosts (NTP/PTP)."""

    def now_ns(self) -> int:
        return time.time_ns()


class ManualClock:
    """A clock tests and replay advance by hand."""

    def __init__(self, start_ns: int = 0) -> None:
        self._now_ns = int(start_ns)

    def now_ns(self) -> int:
        return self._now_ns

    def set(self, now_ns: int) -> None:
        self._now_ns = int(now_ns)

    def advance(self, dt_ns: int) -> None:
        self._now_ns += int(dt_ns)
