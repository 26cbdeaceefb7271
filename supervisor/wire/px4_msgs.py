"""PX4's own zenoh client (v1.17+ `zenoh` module): the px4_msgs it reads and writes, in CDR.

A building block for the shim's `px4-zenoh` adapter (not built yet: see README, "ROS 2 and PX4
without a bridge"). Layouts and hashes from the reference note (rmw_zenoh_px4.md §2.5-2.7,
§3.1), the same in px4_msgs v1.15.0 to main:

    TrajectorySetpoint   uint64 timestamp; float32 position[3], velocity[3], acceleration[3],
                         jerk[3], yaw, yawspeed                       (NED; NaN = not controlled)
    OffboardControlMode  uint64 timestamp; bool position, velocity, acceleration, attitude,
                         body_rate, thrust_and_torque, direct_actuator
    VehicleCommand       uint64 timestamp; float32 param1-4; float64 param5, param6; float32
                         param7; uint32 command; uint8 target_system, target_component,
                         source_system; uint16 source_component; uint8 confirmation; bool
                         from_external
    VehicleOdometry      uint64 timestamp, timestamp_sample; uint8 pose_frame; float32
                         position[3], q[4] (w, x, y, z); uint8 velocity_frame; float32
                         velocity[3], angular_velocity[3], 3 variances[3]; uint8 reset_counter;
                         int8 quality

PX4 overwrites an incoming `timestamp` with its own clock, so 0 is sent; its outgoing stamps are
µs since its boot, never epoch time. PX4 may send bytes past the message (an older publisher
sends its CDR buffer's safety margin): they are ignored. Keys carry no vehicle identity: every
PX4 on one zenoh network reads the same `0/fmu/in/...` keys.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from supervisor.wire.cdr import CDR_LE
from supervisor.wire.errors import WireError
from supervisor.wire.rmw_zenoh import topic_key

TRAJECTORY_SETPOINT = "px4_msgs::msg::dds_::TrajectorySetpoint_"
OFFBOARD_CONTROL_MODE = "px4_msgs::msg::dds_::OffboardControlMode_"
VEHICLE_COMMAND = "px4_msgs::msg::dds_::VehicleCommand_"
VEHICLE_ODOMETRY = "px4_msgs::msg::dds_::VehicleOdometry_"
# computed from the .msg definitions with rosidl's algorithm (note §3.2); a vehicle's own
# liveliness tokens, when present, are the better source (a hash changes with any field)
TYPE_HASHES = {
    TRAJECTORY_SETPOINT: "RIHS01_9a7deb0cb7db5e52b441169a284b90188c4efdf06b302d55cb1db33ca0358c1a",
    OFFBOARD_CONTROL_MODE: (
        "RIHS01_e87463f252f320d2f197d1feadd643b8645e5ef53a2b158dccfdf11372e00f9f"
    ),
    VEHICLE_COMMAND: "RIHS01_1f0ab537807e2e20e04826633ea2c52e5431bea8eb0187152ff23bd07f1dd30b",
    VEHICLE_ODOMETRY: "RIHS01_4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817",
}
TOPICS = {
    TRAJECTORY_SETPOINT: "/fmu/in/trajectory_setpoint",
    OFFBOARD_CONTROL_MODE: "/fmu/in/offboard_control_mode",
    VEHICLE_COMMAND: "/fmu/in/vehicle_command",
    VEHICLE_ODOMETRY: "/fmu/out/vehicle_odometry",
}

VEHICLE_CMD_NAV_RETURN_TO_LAUNCH = 20
VEHICLE_CMD_NAV_LAND = 21
VEHICLE_CMD_DO_SET_MODE = 176
VEHICLE_CMD_DO_FLIGHTTERMINATION = 185
VEHICLE_CMD_COMPONENT_ARM_DISARM = 400
FRAME_NED, FRAME_FRD = 1, 2

_SETPOINT = struct.Struct("<Q3f3f3f3fff")
_MODE = struct.Struct("<Q7?")
_COMMAND = struct.Struct("<Q4fddfIBBBxHB?")
_ODOMETRY = struct.Struct("<QQB3x3f4fB3x3f3f3f3f3fBb")
NAN3 = (math.nan, math.nan, math.nan)


def key(dds_type: str, domain_id: int = 0, namespace: str = "") -> str:
    """The vehicle's data key; `namespace` is a build-time or mapped topic prefix, if any."""
    topic = f"/{namespace.strip('/')}{TOPICS[dds_type]}" if namespace else TOPICS[dds_type]
    return topic_key(domain_id, topic, dds_type, TYPE_HASHES[dds_type])


def encode_velocity_setpoint(
    velocity_ned_mps: tuple[float, float, float], yawspeed_rps: float
) -> bytes:
    """A velocity-only setpoint: position, acceleration, jerk and yaw NaN (not controlled)."""
    return CDR_LE + _SETPOINT.pack(
        0, *NAN3, *velocity_ned_mps, *NAN3, *NAN3, math.nan, yawspeed_rps
    )


def encode_offboard_velocity_mode() -> bytes:
    """The offboard heartbeat for velocity control (velocity true, the rest false)."""
    return CDR_LE + _MODE.pack(0, False, True, False, False, False, False, False)


def encode_vehicle_command(
    command: int,
    params: tuple[float, float, float, float, float, float, float] = (0.0,) * 7,
    *,
    target_system: int = 1,
    target_component: int = 1,
    source_system: int = 1,
    source_component: int = 1,
    confirmation: int = 0,
    from_external: bool = True,
) -> bytes:
    return CDR_LE + _COMMAND.pack(
        0, *params[:4], params[4], params[5], params[6], command,
        target_system, target_component, source_system, source_component, confirmation,
        from_external,
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class VehicleOdometry:
    timestamp_us: int  # since PX4's boot
    pose_frame: int
    position_m: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    velocity_frame: int
    velocity_mps: tuple[float, float, float]


def decode_vehicle_odometry(payload: bytes) -> VehicleOdometry:
    if len(payload) < 4 or payload[:2] != CDR_LE[:2]:
        raise WireError("vehicle_odometry", "no CDR little-endian encapsulation header")
    if len(payload) - 4 < _ODOMETRY.size:
        raise WireError("vehicle_odometry", f"{len(payload) - 4} bytes; needs {_ODOMETRY.size}")
    v = _ODOMETRY.unpack_from(payload, 4)  # bytes past the message are ignored
    position, q, velocity = v[3:6], v[6:10], v[11:14]
    for name, values in (("position", position), ("q", q), ("velocity", velocity)):
        if not all(math.isfinite(x) for x in values):
            raise WireError(f"vehicle_odometry.{name}", "NaN or infinite: invalid estimate")
    if v[2] not in (FRAME_NED, FRAME_FRD):
        raise WireError("vehicle_odometry.pose_frame", f"{v[2]} is neither NED (1) nor FRD (2)")
    return VehicleOdometry(v[0], v[2], position, q, v[10], velocity)
