"""Inputs the service refused (`/fleetsafe/rejected`), counted per kind, field and drone.

A refusal's reason reads "<kind>: <field>: <problem>" (supervisor/service/ingest.py; a refused
key reads "<kind>: key: ..."). The audit counts every one: by kind, by field, by drone or
source, and by the (kind, field, who) group with its first and last log time and one example
reason. Nothing is sampled: the counts cover every refusal in the log. The audit itself does not
depend on the order refusals were written in (each is counted, and applied to the state where it
stands in the file, which is the order the service applied it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from supervisor.core.inputs import Rejected


def parts(kind: str, r: Rejected) -> tuple[str, str, str]:
    """(kind, field, who) of a refusal: the field is what its reason names first."""
    head, _, rest = r.reason.partition(": ")
    if head in ("pose", "cmd_vel", "detections"):
        kind = head
    else:  # no kind prefix: the key says which input it was (as replay/apply.py reads it)
        kind = (
            "pose"
            if r.key.endswith("/pose")
            else ("detections" if "/detections/" in r.key else "cmd_vel")
        )
        rest = r.reason
    fld, sep, _problem = rest.partition(": ")
    who = r.drone_id or r.source_id or f"key {r.key}"
    return kind, (fld if sep else "-"), who


@dataclass
class Refusals:
    count: int = 0
    groups: dict[tuple[str, str, str], dict[str, Any]] = field(default_factory=dict)

    def feed(self, kind: str, recv_ns: int, r: Rejected) -> None:
        self.count += 1
        key = parts(kind, r)
        g = self.groups.get(key)
        if g is None:
            k, f, who = key
            g = self.groups[key] = {
                "kind": k,
                "field": f,
                "who": who,
                "count": 0,
                "first_ns": recv_ns,
                "last_ns": recv_ns,
                "example": r.reason,
            }
        g["count"] += 1
        g["first_ns"] = min(g["first_ns"], recv_ns)
        g["last_ns"] = max(g["last_ns"], recv_ns)

    def result(self) -> dict[str, Any]:
        by: dict[str, dict[str, int]] = {"kind": {}, "field": {}, "who": {}}
        for g in self.groups.values():
            for axis, counts in by.items():
                label = g[axis] if axis != "field" else f"{g['kind']}.{g['field']}"
                counts[label] = counts.get(label, 0) + g["count"]
        groups = sorted(self.groups.values(), key=lambda g: (-g["count"], g["first_ns"]))
        return {
            "count": self.count,
            "by_kind": by["kind"],
            "by_field": by["field"],
            "by_drone": by["who"],
            "groups": groups,
        }
