"""PX4's NED/FRD frames to fleetsafe's world frame (z up), for the PX4 zenoh adapter's pose.

fleetsafe's world is right-handed with z up; with `world_yaw_rad` = 0 its x axis is east and y
north (ENU). PX4 reports position and velocity in its local NED frame (x north, y east, z down)
or FRD (x along the heading at the estimator's origin, y right, z down) and the attitude as the
rotation body FRD -> world, quaternion (w, x, y, z). fleetsafe's orientation is body FLU
(x forward, y left, z up) -> world, (w, x, y, z). The forward direction is `world_to_ned` in
px4.py; this is its inverse, and the attitude's.

    ENU <- NED   (e, n, u) = (y, x, -z)      a 180° turn about the NED axis (1, 1, 0)/sqrt(2)
    FRD <- FLU   (x, -y, -z)                 a 180° turn about x
    world <- ENU turned by -world_yaw_rad about z
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # w, x, y, z

_H = math.sqrt(0.5)
Q_ENU_FROM_NED: Quat = (0.0, _H, _H, 0.0)
Q_FRD_FROM_FLU: Quat = (0.0, 1.0, 0.0, 0.0)


def quat_multiply(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def rotate(q: Quat, v: Vec3) -> Vec3:
    """`v` turned by the unit quaternion `q` (q v q*)."""
    _, x, y, z = quat_multiply(quat_multiply(q, (0.0, *v)), (q[0], -q[1], -q[2], -q[3]))
    return (x, y, z)


def _world_from_enu(world_yaw_rad: float) -> Quat:
    return (math.cos(-world_yaw_rad / 2), 0.0, 0.0, math.sin(-world_yaw_rad / 2))


def ned_to_world(v_ned: Vec3, world_yaw_rad: float = 0.0) -> Vec3:
    """A NED vector (position or velocity) in fleetsafe's world frame: `world_to_ned`'s inverse."""
    north, east, down = v_ned
    c, s = math.cos(world_yaw_rad), math.sin(world_yaw_rad)
    return (c * east + s * north, c * north - s * east, 0.0 - down)


def attitude_to_world(q_ned_frd: Quat, world_yaw_rad: float = 0.0) -> Quat:
    """PX4's attitude (body FRD -> NED) as fleetsafe's (body FLU -> world), unit, w >= 0."""
    q = quat_multiply(
        quat_multiply(_world_from_enu(world_yaw_rad), Q_ENU_FROM_NED),
        quat_multiply(q_ned_frd, Q_FRD_FROM_FLU),
    )
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[0] < 0 else 1.0
    w, x, y, z = (sign * c / norm for c in q)
    return (w, x, y, z)
