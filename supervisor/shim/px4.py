"""PX4 over MAVLink: offboard velocity setpoints and a companion heartbeat (pymavlink, lazily).

Every tick sends SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with a velocity-only type
mask (position, acceleration and yaw ignored; velocity and yaw rate used), so the setpoint stream
runs at the shim's tick rate (default 20 Hz, ten times PX4's 2 Hz offboard minimum). A hover is
the same message with zero velocity and zero yaw rate: PX4 holds its position estimate's velocity
at zero, it does not leave offboard. A HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER) goes out at 1 Hz.

Frames. fleetsafe's world is right-handed with z up. With `world_yaw_rad` = 0 its x axis is east
and y is north (ENU); PX4's local frame is NED (x north, y east, z down). The conversion is the
proper rotation (n, e, d) = (y_enu, x_enu, -z_enu), after turning world x, y by `world_yaw_rad`
(the angle from east to world x, counter-clockwise seen from above) into ENU. Yaw rate flips sign:
counter-clockwise about up is clockwise about down.

pymavlink is an optional dependency (`pip install fleetsafe[px4]`), imported when the adapter is
created. MAVLink 2 is selected unless the environment already chose (`MAVLINK20`).
"""

from __future__ import annotations

import math
import os
from typing import Any

# velocity-only: ignore x, y, z position, the three accelerations and yaw; use vx, vy, vz, yaw rate
TYPE_MASK_VELOCITY_YAW_RATE = 0b0000_0101_1100_0111  # 1479
MAV_FRAME_LOCAL_NED = 1
MAV_COMP_ID_ONBOARD_COMPUTER = 191
HEARTBEAT_PERIOD_NS = 1_000_000_000


def world_to_ned(
    velocity_mps: tuple[float, float, float], yaw_rate_rps: float, world_yaw_rad: float = 0.0
) -> tuple[tuple[float, float, float], float]:
    """World (z up) velocity and yaw rate to PX4 local NED."""
    c, s = math.cos(world_yaw_rad), math.sin(world_yaw_rad)
    x, y, z = velocity_mps
    east = c * x - s * y
    north = s * x + c * y
    return (north, east, 0.0 - z), 0.0 - yaw_rate_rps


class Px4Adapter:
    """Streams offboard velocity setpoints to PX4 on a MAVLink connection.

    `url` is a pymavlink connection string: `udpin:0.0.0.0:14540` beside PX4 SITL,
    `udpout:192.168.1.10:14540`, or a serial device such as `/dev/ttyAMA0` with `baud`.
    """

    def __init__(
        self,
        url: str,
        *,
        baud: int = 921600,
        target_system: int = 1,
        target_component: int = 1,
        source_system: int = 1,
        source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
        world_yaw_rad: float = 0.0,
        connection: Any = None,
    ):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil  # optional dependency: only the PX4 adapter needs it

        self._mavutil = mavutil
        self.conn = connection or mavutil.mavlink_connection(
            url, baud=baud, source_system=source_system, source_component=source_component
        )
        self.target_system = target_system
        self.target_component = target_component
        self.world_yaw_rad = world_yaw_rad
        self._boot_ns: int | None = None
        self._last_heartbeat_ns: int | None = None
        self.setpoints_sent = 0
        self.heartbeats_sent = 0
        self._closed = False

    def _time_boot_ms(self, now_ns: int) -> int:
        if self._boot_ns is None:
            self._boot_ns = now_ns
        return ((now_ns - self._boot_ns) // 1_000_000) & 0xFFFFFFFF

    def _heartbeat(self, now_ns: int) -> None:
        if (
            self._last_heartbeat_ns is not None
            and now_ns - self._last_heartbeat_ns < HEARTBEAT_PERIOD_NS
        ):
            return
        m = self._mavutil.mavlink
        self.conn.mav.heartbeat_send(
            m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE
        )
        self._last_heartbeat_ns = now_ns
        self.heartbeats_sent += 1

    def send_velocity(
        self, velocity_mps: tuple[float, float, float], yaw_rate_rps: float, now_ns: int
    ) -> None:
        self._heartbeat(now_ns)
        (vn, ve, vd), yaw_rate_ned = world_to_ned(velocity_mps, yaw_rate_rps, self.world_yaw_rad)
        self.conn.mav.set_position_target_local_ned_send(
            self._time_boot_ms(now_ns),
            self.target_system,
            self.target_component,
            MAV_FRAME_LOCAL_NED,
            TYPE_MASK_VELOCITY_YAW_RATE,
            0.0,
            0.0,
            0.0,
            vn,
            ve,
            vd,
            0.0,
            0.0,
            0.0,
            0.0,
            yaw_rate_ned,
        )
        self.setpoints_sent += 1

    def hover(self, now_ns: int) -> None:
        self.send_velocity((0.0, 0.0, 0.0), 0.0, now_ns)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.conn.close()
