"""ROS 2 drones: Odometry → `Pose`, Twist ↔ `VelocityCommand`, validated like the JSON inputs.

A Twist carries no stamp: its arrival time is its stamp. The commanded Twist's linear part is
taken as world-frame velocity (x, y horizontal, z up) and angular.z as the yaw rate.
"""

from __future__ import annotations

import math

from supervisor.core.inputs import Pose, VelocityCommand
from supervisor.wire import cdr, limits
from supervisor.wire.errors import WireError


def _bounded(values: tuple[float, ...], bound: float, what: str) -> None:
    for k, v in enumerate(values):
        if abs(v) > bound:
            raise WireError(f"{what}[{k}]", f"{v:g} out of range ±{bound:g}")


def decode_odometry_pose(
    payload: bytes, drone_id: str, recv_ns: int, max_future_ns: int = limits.DEFAULT_MAX_FUTURE_NS
) -> Pose:
    o = cdr.decode_odometry(payload)
    if o.stamp_ns > recv_ns + max_future_ns:
        raise WireError("header.stamp", f"{(o.stamp_ns - recv_ns) * 1e-9:.3f} s in the future")
    _bounded(o.position_m, limits.MAX_POSITION_M, "pose.pose.position")
    x, y, z, w = o.orientation_xyzw
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if abs(norm - 1.0) > limits.QUATERNION_NORM_TOLERANCE:
        raise WireError("pose.pose.orientation", f"norm {norm:.4f} is not 1")
    q = (w, x, y, z)
    _bounded(o.twist.linear, limits.MAX_SPEED_MPS, "twist.twist.linear")
    return Pose(
        drone_id=drone_id,
        stamp_ns=o.stamp_ns if o.stamp_ns > 0 else recv_ns,
        position_m=o.position_m,
        orientation_wxyz=q,
        velocity_mps=cdr.rotate_body_to_world(q, o.twist.linear),
    )


def decode_twist_command(payload: bytes, drone_id: str, recv_ns: int) -> VelocityCommand:
    t = cdr.decode_twist(payload)
    _bounded(t.linear, limits.MAX_SPEED_MPS, "linear")
    _bounded(t.angular, limits.MAX_YAW_RATE_RPS, "angular")
    return VelocityCommand(drone_id, recv_ns, t.linear, t.angular[2])


def encode_limited_twist(velocity_mps: tuple[float, float, float], yaw_rate_rps: float) -> bytes:
    return cdr.encode_twist(cdr.Twist(velocity_mps, (0.0, 0.0, yaw_rate_rps)))
