import struct

import pytest

from supervisor.wire import cdr, ros2
from supervisor.wire.errors import WireError


def test_twist_matches_known_layout() -> None:
    t = cdr.Twist((1.0, -2.0, 0.5), (0.0, 0.0, 0.25))
    expected = bytes.fromhex("00010000") + b"".join(
        struct.pack("<d", v) for v in (1.0, -2.0, 0.5, 0.0, 0.0, 0.25)
    )
    assert len(expected) == 52
    assert cdr.encode_twist(t) == expected
    assert cdr.decode_twist(expected) == t


def _odometry_bytes() -> bytes:
    """Built field by field at the offsets XCDR1 prescribes (not with the codec's writer)."""
    body = bytearray(720)
    struct.pack_into("<iI", body, 0, 12, 345)  # stamp 12 s 345 ns
    struct.pack_into("<I", body, 8, 5)  # "odom" + NUL
    body[12:17] = b"odom\x00"
    # 17..19 padding to 4; child_frame_id length at 20
    struct.pack_into("<I", body, 20, 10)
    body[24:34] = b"base_link\x00"
    # 34..39 padding to 8; pose at 40
    struct.pack_into("<7d", body, 40, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0)
    struct.pack_into("<36d", body, 96, *([0.0] * 35 + [9.0]))
    struct.pack_into("<6d", body, 384, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1)
    struct.pack_into("<36d", body, 432, *([0.0] * 36))
    return bytes.fromhex("00010000") + bytes(body)


def test_odometry_matches_known_layout() -> None:
    raw = _odometry_bytes()
    o = cdr.decode_odometry(raw)
    assert o.stamp_ns == 12_000_000_345
    assert (o.frame_id, o.child_frame_id) == ("odom", "base_link")
    assert o.position_m == (1.0, 2.0, 3.0) and o.orientation_xyzw == (0.0, 0.0, 0.0, 1.0)
    assert o.pose_covariance[35] == 9.0
    assert o.twist.linear == (0.5, 0.0, 0.0) and o.twist.angular[2] == 0.1
    assert cdr.encode_odometry(o) == raw


def test_odometry_twist_rotated_into_world() -> None:
    o = cdr.decode_odometry(_odometry_bytes())
    # yaw 90°: body x is world y
    s = 0.5**0.5
    o2 = cdr.Odometry(o.stamp_ns, "odom", "base_link", o.position_m, (0.0, 0.0, s, s), o.twist)
    p = ros2.decode_odometry_pose(cdr.encode_odometry(o2), "r1", o.stamp_ns)
    assert p.orientation_wxyz == (s, 0.0, 0.0, s)
    assert p.velocity_mps == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"\x00\x01", "no CDR encapsulation"),
        (bytes.fromhex("00000000") + bytes(48), "big-endian"),
        (bytes.fromhex("00010000") + bytes(40), "Twist needs 48"),
        (bytes.fromhex("00010000") + struct.pack("<6d", float("nan"), 0, 0, 0, 0, 0), "non-finite"),
    ],
)
def test_twist_refusals(payload: bytes, match: str) -> None:
    with pytest.raises(WireError, match=match):
        cdr.decode_twist(payload)


def test_truncated_odometry_refused() -> None:
    with pytest.raises(WireError, match="truncated"):
        cdr.decode_odometry(_odometry_bytes()[:300])
    with pytest.raises(WireError, match="string length"):
        cdr.decode_odometry(bytes.fromhex("00010000") + struct.pack("<iII", 0, 0, 10_000))
