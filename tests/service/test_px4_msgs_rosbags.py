"""The px4_msgs and ROS 2 CDR codecs cross-checked with rosbags (an independent pure-Python
CDR and RIHS01 implementation), px4_msgs registered from their .msg definitions
(tests/service/px4_msgs/, transcribed from the reference note §2.7; see its README)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from supervisor.wire import cdr, px4_msgs, rmw_zenoh

typesys = pytest.importorskip("rosbags.typesys")

MSG_DIR = Path(__file__).with_name("px4_msgs")
NAMES = ("TrajectorySetpoint", "OffboardControlMode", "VehicleCommand", "VehicleOdometry")


@pytest.fixture(scope="module")
def store() -> Any:
    ts = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for name in NAMES:
        text = (MSG_DIR / f"{name}.msg").read_text()
        types.update(typesys.get_types_from_msg(text, f"px4_msgs/msg/{name}"))
    ts.register(types)
    return ts


@pytest.mark.parametrize("name", NAMES)
def test_rihs01_from_the_msg_definitions_equals_the_codecs_hashes(store: Any, name: str) -> None:
    assert (
        store.hash_rihs01(f"px4_msgs/msg/{name}")
        == px4_msgs.TYPE_HASHES[f"px4_msgs::msg::dds_::{name}_"]
    )


def test_ros_hashes_equal_rosbags_jazzy_store(store: Any) -> None:
    assert store.hash_rihs01("geometry_msgs/msg/Twist") == rmw_zenoh.TYPE_HASHES[rmw_zenoh.TWIST]
    assert store.hash_rihs01("nav_msgs/msg/Odometry") == rmw_zenoh.TYPE_HASHES[rmw_zenoh.ODOMETRY]


def f32(*values: float) -> np.ndarray:
    return np.array(values, dtype=np.float32)


def test_velocity_setpoint_and_heartbeat_equal_rosbags_cdr(store: Any) -> None:
    ts_cls = store.types["px4_msgs/msg/TrajectorySetpoint"]
    nan3 = f32(math.nan, math.nan, math.nan)
    msg = ts_cls(0, nan3, f32(1.0, -0.5, 0.25), nan3, nan3, math.nan, -0.2)
    ours = px4_msgs.encode_velocity_setpoint((1.0, -0.5, 0.25), -0.2)
    assert bytes(store.serialize_cdr(msg, "px4_msgs/msg/TrajectorySetpoint")) == ours
    back = store.deserialize_cdr(ours, "px4_msgs/msg/TrajectorySetpoint")
    assert back.velocity.tolist() == [1.0, -0.5, 0.25] and np.isnan(back.position).all()
    mode = store.types["px4_msgs/msg/OffboardControlMode"](0, False, True, *[False] * 5)
    serialized = store.serialize_cdr(mode, "px4_msgs/msg/OffboardControlMode")
    assert bytes(serialized) == px4_msgs.encode_offboard_velocity_mode()


def test_vehicle_command_equals_rosbags_cdr(store: Any) -> None:
    params = (1.0, 6.0, 0.0, 0.0, 47.5, -122.25, 3.0)
    ours = px4_msgs.encode_vehicle_command(
        px4_msgs.VEHICLE_CMD_DO_SET_MODE, params, source_component=191
    )
    msg = store.types["px4_msgs/msg/VehicleCommand"](0, *params, 176, 1, 1, 1, 191, 0, True)
    assert bytes(store.serialize_cdr(msg, "px4_msgs/msg/VehicleCommand")) == ours


def test_odometry_serialized_by_rosbags_decodes(store: Any) -> None:
    cls = store.types["px4_msgs/msg/VehicleOdometry"]
    h = math.sqrt(0.5)
    msg = cls(
        123_456_789, 123_456_000, 1, f32(1.5, -2.0, -3.0), f32(h, 0.0, 0.0, h), 1,
        f32(0.5, 0.25, -0.125), f32(0.0, 0.0, 0.1), f32(0.01, 0.01, 0.02),
        f32(0.001, 0.001, 0.001), f32(0.1, 0.1, 0.1), 0, 0,
    )  # fmt: skip
    raw = bytes(store.serialize_cdr(msg, "px4_msgs/msg/VehicleOdometry"))
    assert len(raw) == 4 + 114
    for payload in (raw, raw + bytes(12)):  # as PX4's older publisher sends it: 12 bytes more
        odo = px4_msgs.decode_vehicle_odometry(payload)
        assert odo.timestamp_us == 123_456_789 and odo.pose_frame == 1
        assert odo.position_m == (1.5, -2.0, -3.0) and odo.velocity_mps == (0.5, 0.25, -0.125)
        assert odo.q_wxyz == pytest.approx((h, 0.0, 0.0, h))


def test_twist_equals_rosbags_cdr(store: Any) -> None:
    vec = store.types["geometry_msgs/msg/Vector3"]
    msg = store.types["geometry_msgs/msg/Twist"](vec(1.0, -2.0, 0.5), vec(0.0, 0.0, 0.3))
    ours = cdr.encode_twist(cdr.Twist((1.0, -2.0, 0.5), (0.0, 0.0, 0.3)))
    assert bytes(store.serialize_cdr(msg, "geometry_msgs/msg/Twist")) == ours


@pytest.mark.parametrize(("frame", "child"), [("map", "base_link"), ("odom", "drone7/base")])
def test_odometry_equals_rosbags_cdr(store: Any, frame: str, child: str) -> None:
    t = store.types
    cov = np.arange(36, dtype=np.float64) / 10
    msg = t["nav_msgs/msg/Odometry"](
        t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](1_700_000_000, 5), frame),
        child,
        t["geometry_msgs/msg/PoseWithCovariance"](
            t["geometry_msgs/msg/Pose"](
                t["geometry_msgs/msg/Point"](1.0, 2.0, 3.0),
                t["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.6, 0.8),
            ),
            cov,
        ),
        t["geometry_msgs/msg/TwistWithCovariance"](
            t["geometry_msgs/msg/Twist"](
                t["geometry_msgs/msg/Vector3"](0.5, 0.0, 0.0),
                t["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.1),
            ),
            cov * 2,
        ),
    )
    raw = bytes(store.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
    odo = cdr.decode_odometry(raw)
    assert (odo.stamp_ns, odo.frame_id, odo.child_frame_id) == (1_700_000_000_000_000_005,
                                                                frame, child)  # fmt: skip
    assert odo.position_m == (1.0, 2.0, 3.0) and odo.orientation_xyzw == (0.0, 0.0, 0.6, 0.8)
    assert odo.twist_covariance == tuple((cov * 2).tolist())
    assert cdr.encode_odometry(odo) == raw
