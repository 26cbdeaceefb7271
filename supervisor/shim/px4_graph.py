"""What a PX4 vehicle's liveliness tokens say: which type hash, and how many vehicles per key.

PX4's zenoh module (with `ZENOH_RMW_LIVELINESS=y`, its default) declares rmw_zenoh endpoint
tokens, one per topic it reads (`MS`) or writes (`MP`), under its node `px4_<board guid>`:

    @ros2_lv/<domain>/<zid>/0/11/MS/%/%/px4_<guid>/%fmu%in%trajectory_setpoint/
        px4_msgs::msg::dds_::TrajectorySetpoint_/RIHS01_<hash>/::,7:,:,:,,

From them this module answers, per topic: the type hash the vehicle uses (so the shim publishes
on the key the vehicle really subscribes to: a Humble build's `TypeHashNotSupported`, say), and
how many PX4 nodes read it (two means one setpoint reaches two vehicles). Tokens whose node is
not `px4_...` (a `ros2 topic echo`, the shim itself) are ignored; extra trailing chunks (Rolling's
`/<backends>`) are tolerated.

A hash that is neither the computed one nor `TypeHashNotSupported` means the vehicle's message
definition differs from the layout the shim encodes: it is refused (`resolve` returns a reason)
unless `trust_type_hashes`, because a setpoint in the wrong layout is worse than none.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from supervisor.wire.rmw_zenoh import HASH_NOT_SUPPORTED, LIVELINESS


@dataclass(frozen=True, slots=True)
class Endpoint:
    node: str  # <zid>/<node name>: one vehicle
    kind: str  # MS or MP
    topic: str  # /fmu/in/trajectory_setpoint
    dds_type: str
    type_hash: str


def parse_token(key: str, domain_id: int) -> Endpoint | None:
    """An endpoint token of `domain_id` from a PX4 node, or None for anything else."""
    parts = key.split("/")
    if len(parts) < 13 or parts[0] != LIVELINESS or parts[1] != str(domain_id):
        return None
    kind, node = parts[5], parts[8]
    if kind not in ("MS", "MP") or not node.startswith("px4_"):
        return None
    topic = parts[9].replace("%", "/")
    return Endpoint(f"{parts[2]}/{node}", kind, topic, parts[10], parts[11].replace("%", "/"))


@dataclass(frozen=True, slots=True)
class Resolution:
    type_hash: str | None  # None: do not use this topic
    source: str  # "computed" (no token), "discovered", or why it is refused


class VehicleGraph:
    """The live set of PX4 endpoint tokens of one domain (fed by a liveliness subscriber)."""

    def __init__(self, domain_id: int, trust_type_hashes: bool = False) -> None:
        self.domain_id = domain_id
        self.trust_type_hashes = trust_type_hashes
        self._lock = threading.Lock()
        self._endpoints: dict[str, Endpoint] = {}  # by token key

    def on_token(self, key: str, alive: bool) -> None:
        endpoint = parse_token(key, self.domain_id)
        if endpoint is None:
            return
        with self._lock:
            if alive:
                self._endpoints[key] = endpoint
            else:
                self._endpoints.pop(key, None)

    def _matching(self, kind: str, topic: str, dds_type: str) -> list[Endpoint]:
        with self._lock:
            return [
                e
                for e in self._endpoints.values()
                if e.kind == kind and e.topic == topic and e.dds_type == dds_type
            ]

    def vehicles(self, kind: str, topic: str, dds_type: str) -> set[str]:
        """The PX4 nodes with a `kind` endpoint on `topic`."""
        return {e.node for e in self._matching(kind, topic, dds_type)}

    def resolve(self, kind: str, topic: str, dds_type: str, computed: str) -> Resolution:
        hashes = {e.type_hash for e in self._matching(kind, topic, dds_type)}
        if not hashes:
            return Resolution(computed, "computed")
        if len(hashes) > 1:
            return Resolution(None, f"vehicles disagree on {topic}'s type hash: {sorted(hashes)}")
        (found,) = hashes
        if found in (computed, HASH_NOT_SUPPORTED) or self.trust_type_hashes:
            return Resolution(found, "discovered")
        return Resolution(
            None,
            f"the vehicle's {dds_type} hash {found} is not the layout this shim encodes "
            f"({computed}); set px4_trust_type_hashes only after checking the .msg",
        )
