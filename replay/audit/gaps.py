"""Gaps in the record: a stream silent for longer than its timeout, a decision stream that
stops, records the recorder dropped, and a log's unreadable tail."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Gaps:
    threshold_ns: dict[str, int]  # by stream kind: pose, cmd_vel, detections, decision
    gaps: list[dict[str, Any]] = field(default_factory=list)
    total_gaps: int = 0
    _last: dict[tuple[str, str], int] = field(default_factory=dict)

    def feed(self, ident: str, kind: str, t_ns: int) -> None:
        """One record of stream `kind` for drone or source `ident`."""
        key = (kind, ident)
        last = self._last.get(key)
        self._last[key] = t_ns
        if last is None:
            return
        limit = self.threshold_ns.get(kind)
        if limit is not None and t_ns - last > limit:
            self.total_gaps += 1
            if len(self.gaps) < 100:
                stream = (
                    f"/detections/{ident}" if kind == "detections" else f"/drone/{ident}/{kind}"
                )
                self.gaps.append(
                    {"stream": stream, "start_ns": last, "duration_s": (t_ns - last) / 1e9}
                )

    def result(self) -> dict[str, Any]:
        return {
            "count": self.total_gaps,
            "gaps": self.gaps,
            "thresholds_s": {k: v / 1e9 for k, v in self.threshold_ns.items()},
        }
