"""Every zenoh key expression of the wire contract, in one place.

JSON drones and detectors use the `fleetsafe/...` space; ROS 2 drones bridged with
zenoh-bridge-ros2dds use their namespace (`<ns>/cmd_vel`, `<ns>/odom`, `<ns>/cmd_vel_limited`);
ROS 2 drones on rmw_zenoh the same topics on rmw_zenoh's keys
(`<domain>/<ns>/cmd_vel/geometry_msgs::msg::dds_::Twist_/<type hash>`, see rmw_zenoh.py).
"""

from __future__ import annotations

import re

from supervisor.wire import rmw_zenoh
from supervisor.wire.rmw_zenoh import Distro

PREFIX = "fleetsafe"

POSE = "pose"
CMD_VEL = "cmd_vel"
CMD_VEL_LIMITED = "cmd_vel_limited"
CAPS = "caps"

# An id is one key chunk: no '/', no wildcard or selector characters.
ID_PATTERN = r"^[A-Za-z0-9_\-.]{1,64}$"
_ID = re.compile(ID_PATTERN)
# A ROS namespace as the bridge maps it: chunks of ROS name characters, no leading '/'.
NAMESPACE_PATTERN = r"^[A-Za-z0-9_]+(/[A-Za-z0-9_]+)*$"

ALL_POSES = f"{PREFIX}/drone/*/{POSE}"
ALL_COMMANDS = f"{PREFIX}/drone/*/{CMD_VEL}"
ALL_LIMITED = f"{PREFIX}/drone/*/{CMD_VEL_LIMITED}"
ALL_DETECTIONS = f"{PREFIX}/detections/*"


def valid_id(name: str) -> bool:
    return bool(_ID.match(name))


def drone_key(drone_id: str, kind: str) -> str:
    return f"{PREFIX}/drone/{drone_id}/{kind}"


def pose(drone_id: str) -> str:
    return drone_key(drone_id, POSE)


def cmd_vel(drone_id: str) -> str:
    return drone_key(drone_id, CMD_VEL)


def cmd_vel_limited(drone_id: str) -> str:
    return drone_key(drone_id, CMD_VEL_LIMITED)


def caps(drone_id: str) -> str:
    return drone_key(drone_id, CAPS)


def detections(source_id: str) -> str:
    return f"{PREFIX}/detections/{source_id}"


def status(supervisor_id: str) -> str:
    return f"{PREFIX}/supervisor/{supervisor_id}/status"


def alive(supervisor_id: str) -> str:
    return f"{PREFIX}/supervisor/{supervisor_id}/alive"


def ros_cmd_vel(namespace: str) -> str:
    return f"{namespace}/cmd_vel"


def ros_odom(namespace: str) -> str:
    return f"{namespace}/odom"


def ros_cmd_vel_limited(namespace: str) -> str:
    return f"{namespace}/cmd_vel_limited"


def drone_id_of(key: str) -> str | None:
    """The drone id in `fleetsafe/drone/<id>/<kind>`, or None for any other key."""
    parts = key.split("/")
    if len(parts) == 4 and parts[0] == PREFIX and parts[1] == "drone":
        return parts[2]
    return None


def source_id_of(key: str) -> str | None:
    parts = key.split("/")
    if len(parts) == 3 and parts[0] == PREFIX and parts[1] == "detections":
        return parts[2]
    return None


# ROS 2 nodes on rmw_zenoh (no bridge): the same topics as the bridge's, on rmw_zenoh's keys
def _rmw(domain_id: int, namespace: str, topic: str, dds_type: str, distro: Distro) -> str:
    hash_chunk = rmw_zenoh.type_hash(dds_type, distro)
    return rmw_zenoh.topic_key(domain_id, f"/{namespace}/{topic}", dds_type, hash_chunk)


def rmw_odom(domain_id: int, namespace: str, distro: Distro) -> str:
    return _rmw(domain_id, namespace, "odom", rmw_zenoh.ODOMETRY, distro)


def rmw_cmd_vel(domain_id: int, namespace: str, distro: Distro) -> str:
    return _rmw(domain_id, namespace, "cmd_vel", rmw_zenoh.TWIST, distro)


def rmw_cmd_vel_limited(domain_id: int, namespace: str, distro: Distro) -> str:
    return _rmw(domain_id, namespace, "cmd_vel_limited", rmw_zenoh.TWIST, distro)
