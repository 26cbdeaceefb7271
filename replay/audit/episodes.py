"""Stale-input episodes: spans where a drone's decisions were forced by a stale or invalid
input, and whether the supervisor answered conservatively throughout.

Pose and command problems must produce a zero output (hover); a silent detection source must
make the cap no larger than the contact-force cap (a person assumed anywhere it covers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from supervisor.core.reasons import Flag

HOVER_BINDINGS = {
    "pose_stale",
    "pose_invalid",
    "command_stale",
    "command_invalid",
    "input_nonfinite",
}
_SOURCE_FLAGS = {"source_stale", "no_sources"}
_SOURCE_BITS = int(Flag.SOURCE_STALE | Flag.NO_SOURCES)


@dataclass
class Episode:
    drone_id: str
    kind: str
    start_ns: int
    end_ns: int
    decisions: int = 0
    handled: bool = True
    detail: str = ""
    opened: int = 0  # the order episodes were opened in (ties in start_ns keep it)

    def as_dict(self) -> dict[str, Any]:
        return {
            "drone_id": self.drone_id,
            "kind": self.kind,
            "start_ns": self.start_ns,
            "duration_s": (self.end_ns - self.start_ns) / 1e9,
            "decisions": self.decisions,
            "handled_conservatively": self.handled,
            "detail": self.detail,
        }


_NONE: frozenset[str] = frozenset()


def _kinds(d: Any) -> frozenset[str] | set[str]:
    hover = d.binding in HOVER_BINDINGS
    if not hover and not d.flags & _SOURCE_BITS:
        return _NONE
    kinds = {d.binding} if hover else set()
    if not d.flags & _SOURCE_BITS:
        return kinds
    for f in d.flag_labels:
        if f in _SOURCE_FLAGS:
            kinds.add(f"{f}:{d.stale_source_id}" if d.stale_source_id else f)
    return kinds


def _handled(kind: str, d: Any) -> bool:
    lim = d.limited_velocity_mps
    if kind in HOVER_BINDINGS:
        return lim.x == 0.0 and lim.y == 0.0 and lim.z == 0.0
    return bool(d.cap_mps <= d.force_cap_mps)


@dataclass
class StaleEpisodes:
    episodes: list[Episode] = field(default_factory=list)
    _open: dict[str, dict[str, Episode]] = field(default_factory=dict)  # drone -> kind -> open
    _opened: int = 0

    def feed_row(self, d: Any, drone: str, binding: str) -> None:
        """`feed`, with the row's drone and binding read by the caller: most rows are quiet
        (no stale input, no episode open) and end here."""
        quiet = binding not in HOVER_BINDINGS and not d.flags & _SOURCE_BITS
        if quiet and not self._open.get(drone):
            return
        self.feed(d)

    def feed(self, d: Any) -> None:
        now = _kinds(d)
        drone = d.drone_id
        mine = self._open.get(drone)
        if not now and not mine:
            return
        if mine is None:
            mine = self._open[drone] = {}
        for kind in [k for k in mine if k not in now]:
            ep = mine.pop(kind)
            ep.end_ns = d.stamp_ns
            self.episodes.append(ep)
        for kind in now:
            hit = mine.get(kind)
            if hit is None:
                hit = mine[kind] = Episode(drone, kind, d.stamp_ns, d.stamp_ns, opened=self._opened)
                self._opened += 1
            ep = hit
            ep.decisions += 1
            ep.end_ns = d.stamp_ns
            if not _handled(kind, d):
                ep.handled = False
                ep.detail = d.reason

    def result(self) -> dict[str, Any]:
        still = sorted(
            (ep for mine in self._open.values() for ep in mine.values()), key=lambda e: e.opened
        )
        eps = sorted([*self.episodes, *still], key=lambda e: e.start_ns)
        return {
            "episodes": [e.as_dict() for e in eps],
            "count": len(eps),
            "all_handled": all(e.handled for e in eps),
        }
