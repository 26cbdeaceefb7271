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
    # the recorder's runs of drops (log time: from the first drop, or a dead writer's last
    # checkpoint, to the resync), as met so far: a gap that overlaps one is the recorder's
    # loss, not a stream that went silent
    drop_runs_ns: list[tuple[int, int]] = field(default_factory=list)
    open_run_since_ns: int | None = None  # a run begun and not yet resynced
    gaps_in_drop_runs: int = 0

    def begin_drop_run(self, since_ns: int) -> None:
        """A run of the recorder's drops begins at `since_ns` (one already open goes on: a
        file rotated inside a run restates its begin)."""
        if self.open_run_since_ns is None:
            self.open_run_since_ns = since_ns

    def end_drop_run(self, resynced_ns: int) -> None:
        """The open run ends with its resync at `resynced_ns`."""
        if self.open_run_since_ns is not None:
            self.drop_runs_ns.append((self.open_run_since_ns, resynced_ns))
            self.open_run_since_ns = None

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
        # the runs met so far, and one still open (a restart's records queued before its
        # resync come first)
        since = self.open_run_since_ns
        lost = (since is not None and t_ns >= since) or any(
            a <= t_ns and b >= last_ns for a, b in self.drop_runs_ns
        )
        self.gaps_in_drop_runs += lost
        if len(self.gaps) < 100:
            stream = f"/detections/{ident}" if kind == "detections" else f"/drone/{ident}/{kind}"
            self.gaps.append(
                {"stream": stream, "start_ns": last_ns, "duration_s": (t_ns - last_ns) / 1e9,
                 "in_drop_run": lost}
            )  # fmt: skip

    def result(self) -> dict[str, Any]:
        return {
            "count": self.total_gaps,
            "in_drop_runs": self.gaps_in_drop_runs,
            "gaps": self.gaps,
            "thresholds_s": {k: v / 1e9 for k, v in self.threshold_ns.items()},
        }
