"""px4_msgs in CDR against the reference note's vectors (rmw_zenoh_px4.md §4.2, TV2-TV3,
TV11-TV13), and VehicleOdometry as PX4 may send it."""

from __future__ import annotations

import math
import struct

import pytest

from supervisor.wire import px4_msgs
from supervisor.wire.errors import WireError

TV2 = (
    "0/fmu/in/trajectory_setpoint/px4_msgs::msg::dds_::TrajectorySetpoint_/"
    "RIHS01_9a7deb0cb7db5e52b441169a284b90188c4efdf06b302d55cb1db33ca0358c1a"
)
TV3 = (
    "0/fmu/out/vehicle_odometry/px4_msgs::msg::dds_::VehicleOdometry_/"
    "RIHS01_4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817"
)
TV11 = bytes.fromhex(
    "00010000" "0000000000000000" "0000c07f0000c07f0000c07f" "0000803f000000bf00000000"
    "0000c07f0000c07f0000c07f" "0000c07f0000c07f0000c07f" "0000c07f" "00000000"
)  # fmt: skip
TV12 = bytes.fromhex("00010000000000000000000000010000000000")
TV13 = bytes.fromhex(
    "00010000" "0000000000000000" "0000803f" "00000000" "00000000" "00000000"
    "0000000000000000" "0000000000000000" "00000000" "90010000" "01" "01" "01" "00" "0100"
    "00" "01"
)  # fmt: skip


def test_keys_tv2_tv3() -> None:
    assert px4_msgs.key(px4_msgs.TRAJECTORY_SETPOINT) == TV2
    assert px4_msgs.key(px4_msgs.VEHICLE_ODOMETRY) == TV3
    # per-vehicle isolation by domain or prefix changes the key (note §2.9)
    assert px4_msgs.key(px4_msgs.TRAJECTORY_SETPOINT, 2).startswith("2/fmu/in/")
    assert px4_msgs.key(px4_msgs.TRAJECTORY_SETPOINT, 0, "drone1").startswith(
        "0/drone1/fmu/in/trajectory_setpoint/"
    )


def test_velocity_setpoint_tv11() -> None:
    assert px4_msgs.encode_velocity_setpoint((1.0, -0.5, 0.0), 0.0) == TV11


def test_offboard_heartbeat_tv12() -> None:
    assert px4_msgs.encode_offboard_velocity_mode() == TV12


def test_arm_command_tv13() -> None:
    arm = px4_msgs.encode_vehicle_command(
        px4_msgs.VEHICLE_CMD_COMPONENT_ARM_DISARM, (1.0, 0, 0, 0, 0, 0, 0)
    )
    assert arm == TV13


def odometry(position: tuple[float, float, float], frame: int = 1, tail: bytes = b"") -> bytes:
    body = struct.pack(
        "<QQB3x3f4fB3x3f3f3f3f3fBb",
        123_456, 123_400, frame, *position, 1.0, 0.0, 0.0, 0.0, 1, 0.5, -0.25, 0.0,
        *([0.0] * 12), 0, 0,
    )  # fmt: skip
    assert len(body) == 114  # the note's size
    return b"\x00\x01\x00\x00" + body + tail


def test_vehicle_odometry_with_trailing_bytes() -> None:
    o = px4_msgs.decode_vehicle_odometry(odometry((1.0, 2.0, -1.5), tail=b"\x00" * 12))
    assert o.timestamp_us == 123_456 and o.pose_frame == px4_msgs.FRAME_NED
    assert o.position_m == (1.0, 2.0, -1.5) and o.q_wxyz == (1.0, 0.0, 0.0, 0.0)
    assert o.velocity_mps == (0.5, -0.25, 0.0)


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        (odometry((math.nan, 0.0, 0.0)), "vehicle_odometry.position"),
        (odometry((0.0, 0.0, 0.0), frame=0), "vehicle_odometry.pose_frame"),
        (odometry((0.0, 0.0, 0.0))[:100], "vehicle_odometry"),
        (b"\x00\x00\x00\x00" + odometry((0.0, 0.0, 0.0))[4:], "vehicle_odometry"),
    ],
)
def test_bad_vehicle_odometry_refused_by_name(payload: bytes, field: str) -> None:
    with pytest.raises(WireError) as err:
        px4_msgs.decode_vehicle_odometry(payload)
    assert err.value.field == field
