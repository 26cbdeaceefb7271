"""Gaps in the record: a stream silent for longer than its timeout, a decision stream that
stops, records the recorder dropped, and a log's unreadable tail."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Feed = Callable[[str, int], None]  # (drone or source id, t_ns)


@dataclass
class Gaps:
    threshold_ns: dict[str, int]  # by stream kind: pose, cmd_vel, detections, decision
    gaps: list[dict[str, Any]] = field(default_factory=list)
    total_gaps: int = 0
    _last: dict[str, dict[str, int]] = field(default_factory=dict)  # kind -> id -> last t_ns
    _feeds: dict[str, Feed] = field(default_factory=dict)

    def feed(self, ident: str, kind: str, t_ns: int) -> None:
        """One record of stream `kind` for drone or source `ident`."""
        (self._feeds.get(kind) or self.stream(kind))(ident, t_ns)

    def stream(self, kind: str) -> Feed:
        """`feed` for one kind of stream, its state and threshold looked up once (a log has
        a record per drone per stream per tick)."""
        hit = self._feeds.get(kind)
        if hit is not None:
            return hit
        last_of = self._last.setdefault(kind, {})
        get, limit = last_of.get, self.threshold_ns.get(kind)

        def feed(ident: str, t_ns: int) -> None:
            last = get(ident)
            last_of[ident] = t_ns
            if last is not None and limit is not None and t_ns - last > limit:
                self._gap(kind, ident, last, t_ns)

        self._feeds[kind] = feed
        return feed

    def _gap(self, kind: str, ident: str, last_ns: int, t_ns: int) -> None:
        self.total_gaps += 1
        if len(self.gaps) < 100:
            stream = f"/detections/{ident}" if kind == "detections" else f"/drone/{ident}/{kind}"
            self.gaps.append(
                {"stream": stream, "start_ns": last_ns, "duration_s": (t_ns - last_ns) / 1e9}
            )

    def result(self) -> dict[str, Any]:
        return {
            "count": self.total_gaps,
            "gaps": self.gaps,
            "thresholds_s": {k: v / 1e9 for k, v in self.threshold_ns.items()},
        }
