"""fleetsafe as a ROS 2 node on rmw_zenoh: its endpoints, their tokens and GIDs.

One node, `fleetsafe_<supervisor id>` in namespace `/`, per ROS domain that has a drone with
`codec = "rmw_zenoh"`, with node id 0. Per such drone (in config order, k = 0, 1, ...) three
endpoints with entity ids 3k+1, 3k+2, 3k+3:

    MS  /<ns>/odom             nav_msgs/msg/Odometry       BEST_EFFORT, VOLATILE, KEEP_LAST 1
    MS  /<ns>/cmd_vel          geometry_msgs/msg/Twist     BEST_EFFORT, VOLATILE, KEEP_LAST 1
    MP  /<ns>/cmd_vel_limited  geometry_msgs/msg/Twist     RELIABLE, VOLATILE, KEEP_LAST 1

(subscriptions keep only the newest sample, as the service's inbox does; a best-effort
subscription matches any publisher). A publisher's GID, in its attachments, is the one
rmw_zenoh derives from its token, so `ros2 topic info -v` and the samples agree.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from supervisor.service.config import DroneConfig, FleetConfig
from supervisor.wire import keys, rmw_zenoh
from supervisor.wire.rmw_zenoh import BEST_EFFORT, RELIABLE, Distro, Node, Qos

SUBSCRIPTION_QOS = Qos(reliability=BEST_EFFORT, depth=1)
PUBLISHER_QOS = Qos(reliability=RELIABLE, depth=1)
NODE_ID = 0
KeyOf = Callable[[int, str, Distro], str]
Role = Literal["pose", "cmd_vel", "limited"]
# per drone: role, kind, topic under its namespace, DDS type, data key, QoS
_ENDPOINTS: tuple[tuple[Role, Literal["MP", "MS"], str, str, KeyOf, Qos], ...] = (
    ("pose", "MS", "odom", rmw_zenoh.ODOMETRY, keys.rmw_odom, SUBSCRIPTION_QOS),
    ("cmd_vel", "MS", "cmd_vel", rmw_zenoh.TWIST, keys.rmw_cmd_vel, SUBSCRIPTION_QOS),
    ("limited", "MP", "cmd_vel_limited", rmw_zenoh.TWIST, keys.rmw_cmd_vel_limited, PUBLISHER_QOS),
)


@dataclass(frozen=True, slots=True)
class Endpoint:
    drone_id: str
    role: Role
    kind: Literal["MP", "MS"]
    topic: str  # fully qualified ROS name
    key: str  # data key
    token: str  # liveliness token
    gid: bytes


def node_name(supervisor_id: str) -> str:
    """A valid ROS node name: letters, digits and '_' only."""
    return "fleetsafe_" + re.sub(r"[^A-Za-z0-9_]", "_", supervisor_id)


class RmwGraph:
    def __init__(self, config: FleetConfig, zid: str) -> None:
        drones = [d for d in config.drones if d.codec == "rmw_zenoh" and d.ros_namespace]
        name = node_name(config.supervisor_id)
        self.nodes = {
            dom: Node(dom, zid, NODE_ID, name) for dom in sorted({d.domain_id for d in drones})
        }
        self.endpoints: list[Endpoint] = []
        for k, d in enumerate(drones):
            self.endpoints += self._drone(d, 3 * k + 1)
        self.limited = {e.drone_id: e for e in self.endpoints if e.role == "limited"}

    def _drone(self, d: DroneConfig, eid: int) -> list[Endpoint]:
        node, ns, distro = self.nodes[d.domain_id], d.ros_namespace or "", d.distro
        out = []
        for offset, (role, kind, topic, dds_type, key_of, qos) in enumerate(_ENDPOINTS):
            fq = f"/{ns}/{topic}"
            hash_chunk = rmw_zenoh.type_hash(dds_type, distro)
            token = node.endpoint_token(eid + offset, kind, fq, dds_type, hash_chunk, qos)
            data_key = key_of(d.domain_id, ns, distro)
            gid = rmw_zenoh.gid_of(token)
            out.append(Endpoint(d.id, role, kind, fq, data_key, token, gid))
        return out

    def tokens(self) -> list[str]:
        return [n.token() for n in self.nodes.values()] + [e.token for e in self.endpoints]
