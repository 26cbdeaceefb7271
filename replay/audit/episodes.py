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
    _open: dict[tuple[str, str], Episode] = field(default_factory=dict)

    def feed(self, d: Any) -> None:
        now = _kinds(d)
        if not now and not self._open:
            return
        for key in [k for k in self._open if k[0] == d.drone_id and k[1] not in now]:
            ep = self._open.pop(key)
            ep.end_ns = d.stamp_ns
            self.episodes.append(ep)
        for kind in now:
            ep = self._open.setdefault(
                (d.drone_id, kind), Episode(d.drone_id, kind, d.stamp_ns, d.stamp_ns)
            )
            ep.decisions += 1
            ep.end_ns = d.stamp_ns
            if not _handled(kind, d):
                ep.handled = False
                ep.detail = d.reason

    def result(self) -> dict[str, Any]:
        eps = sorted([*self.episodes, *self._open.values()], key=lambda e: e.start_ns)
        return {
            "episodes": [e.as_dict() for e in eps],
            "count": len(eps),
            "all_handled": all(e.handled for e in eps),
        }
