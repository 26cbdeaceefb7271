"""Refused inputs: counted per kind and reason, logged at a bounded rate per key.

A flood of bad payloads on one key costs a counter increment each, and one log line per
interval (with how many were suppressed), so it can never slow the loop or fill a disk.
"""

from __future__ import annotations

import logging
from collections import Counter

log = logging.getLogger("fleetsafe.service")


class Rejections:
    def __init__(self, log_interval_ns: int) -> None:
        self.log_interval_ns = log_interval_ns
        self.by_kind: Counter[str] = Counter()
        self.by_field: Counter[str] = Counter()  # "<kind>:<field>"
        self.total = 0
        self._last_log_ns: dict[str, int] = {}
        self._suppressed: Counter[str] = Counter()
        self.last: dict[str, str] = {}  # key -> last reason (bounded: configured keys + 256)

    def record(self, kind: str, key: str, field: str, reason: str, now_ns: int) -> None:
        self.total += 1
        self.by_kind[kind] += 1
        self.by_field[f"{kind}:{field}"] += 1
        if key in self.last or len(self.last) < 4096:
            self.last[key] = reason
        last = self._last_log_ns.get(key)
        if last is not None and now_ns - last < self.log_interval_ns:
            self._suppressed[key] += 1
            return
        if len(self._last_log_ns) > 4096:
            self._last_log_ns.clear()
        self._last_log_ns[key] = now_ns
        more = self._suppressed.pop(key, 0)
        tail = f" ({more} more since the last report)" if more else ""
        log.warning("rejected %s on %s: %s%s", kind, key, reason, tail)

    def summary(self) -> dict[str, object]:
        return {
            "total": self.total,
            "by_kind": dict(self.by_kind),
            "by_field": dict(self.by_field.most_common(20)),
        }
