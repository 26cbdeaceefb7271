"""ROS 2 messages in CDR (XCDR1, little endian), written by hand with `struct`.

What zenoh-bridge-ros2dds carries for a ROS 2 topic is the DDS serialized payload: a 4-byte
encapsulation header (`00 01` = CDR little endian, then two option bytes `00 00`), then the
message in classic CDR, where every primitive is aligned to its own size (float64 to 8)
relative to the first byte after the header, and a string is a uint32 length that counts the
terminating NUL, the bytes, and the NUL.

    geometry_msgs/msg/Twist     linear (x, y, z), angular (x, y, z): 6 × float64 = 48 bytes
    nav_msgs/msg/Odometry       std_msgs/Header {stamp {int32 sec, uint32 nanosec}, string
                                frame_id}, string child_frame_id, PoseWithCovariance {Pose
                                {position xyz, orientation xyzw}, float64[36]},
                                TwistWithCovariance {Twist, float64[36]}

ROS quaternions are (x, y, z, w); fleetsafe's are (w, x, y, z). Odometry's twist is expressed
in the child (body) frame by ROS convention; `decode_odometry` rotates it into the world frame.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from supervisor.wire.errors import WireError

CDR_LE = b"\x00\x01\x00\x00"
CDR_BE = b"\x00\x00\x00\x00"
_TWIST = struct.Struct("<6d")
_TIME = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_POSE = struct.Struct("<7d")
_COV = struct.Struct("<36d")


@dataclass(frozen=True, slots=True)
class Twist:
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Odometry:
    stamp_ns: int
    frame_id: str
    child_frame_id: str
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    twist: Twist  # child (body) frame
    pose_covariance: tuple[float, ...] = (0.0,) * 36
    twist_covariance: tuple[float, ...] = (0.0,) * 36


class _Writer:
    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        self.buf.extend(b"\x00" * (-len(self.buf) % n))

    def pack(self, s: struct.Struct, *values: object) -> None:
        self.buf.extend(s.pack(*values))

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.align(4)
        self.pack(_U32, len(data))
        self.buf.extend(data)


class _Reader:
    def __init__(self, body: memoryview) -> None:
        self.body = body
        self.pos = 0

    def align(self, n: int) -> None:
        self.pos += -self.pos % n

    def unpack(self, s: struct.Struct, what: str) -> tuple[object, ...]:
        if self.pos + s.size > len(self.body):
            raise WireError(what, f"truncated: needs {s.size} bytes at offset {self.pos}")
        out = s.unpack_from(self.body, self.pos)
        self.pos += s.size
        return out

    def string(self, what: str) -> str:
        self.align(4)
        (n,) = self.unpack(_U32, what)
        assert isinstance(n, int)
        if n == 0 or self.pos + n > len(self.body):
            raise WireError(what, f"string length {n} does not fit the payload")
        raw = bytes(self.body[self.pos : self.pos + n])
        self.pos += n
        if raw[-1] != 0:
            raise WireError(what, "string is not NUL-terminated")
        try:
            return raw[:-1].decode()
        except UnicodeDecodeError:
            raise WireError(what, "string is not UTF-8") from None


def _body(payload: bytes, what: str) -> memoryview:
    if len(payload) < 4:
        raise WireError(what, f"{len(payload)} bytes: no CDR encapsulation header")
    header = payload[:4]
    if header[:2] != CDR_LE[:2]:
        kind = "big-endian CDR" if header[:2] == CDR_BE[:2] else f"encapsulation {header[:2].hex()}"
        raise WireError(what, f"{kind} is not supported (expected CDR little endian 0001)")
    return memoryview(payload)[4:]


def _finite(values: tuple[float, ...], what: str) -> None:
    for k, v in enumerate(values):
        if not math.isfinite(v):
            raise WireError(f"{what}[{k}]", "non-finite")


def encode_twist(t: Twist) -> bytes:
    return CDR_LE + _TWIST.pack(*t.linear, *t.angular)


def decode_twist(payload: bytes) -> Twist:
    body = _body(payload, "twist")
    if len(body) < _TWIST.size:
        raise WireError("twist", f"{len(body)} bytes after the header; a Twist needs 48")
    v = _TWIST.unpack_from(body, 0)
    _finite(v, "twist")
    return Twist((v[0], v[1], v[2]), (v[3], v[4], v[5]))


def encode_odometry(o: Odometry) -> bytes:
    w = _Writer()
    sec, nsec = divmod(o.stamp_ns, 1_000_000_000)
    w.pack(_TIME, sec, nsec)
    w.string(o.frame_id)
    w.string(o.child_frame_id)
    w.align(8)
    w.pack(_POSE, *o.position_m, *o.orientation_xyzw)
    w.pack(_COV, *o.pose_covariance)
    w.pack(_TWIST, *o.twist.linear, *o.twist.angular)
    w.pack(_COV, *o.twist_covariance)
    return CDR_LE + bytes(w.buf)


def decode_odometry(payload: bytes) -> Odometry:
    r = _Reader(_body(payload, "odometry"))
    sec, nsec = r.unpack(_TIME, "header.stamp")
    assert isinstance(sec, int) and isinstance(nsec, int)
    if nsec >= 1_000_000_000:
        raise WireError("header.stamp.nanosec", f"{nsec} is not below 1e9")
    frame = r.string("header.frame_id")
    child = r.string("child_frame_id")
    r.align(8)
    pose = r.unpack(_POSE, "pose.pose")
    pcov = r.unpack(_COV, "pose.covariance")
    tw = r.unpack(_TWIST, "twist.twist")
    tcov = r.unpack(_COV, "twist.covariance")
    p = tuple(float(x) for x in pose)  # type: ignore[arg-type]
    t = tuple(float(x) for x in tw)  # type: ignore[arg-type]
    _finite(p[:3], "pose.pose.position")
    _finite(p[3:], "pose.pose.orientation")
    _finite(t, "twist.twist")
    return Odometry(
        stamp_ns=sec * 1_000_000_000 + nsec,
        frame_id=frame,
        child_frame_id=child,
        position_m=(p[0], p[1], p[2]),
        orientation_xyzw=(p[3], p[4], p[5], p[6]),
        twist=Twist((t[0], t[1], t[2]), (t[3], t[4], t[5])),
        pose_covariance=tuple(float(x) for x in pcov),  # type: ignore[arg-type]
        twist_covariance=tuple(float(x) for x in tcov),  # type: ignore[arg-type]
    )


def rotate_body_to_world(
    q_wxyz: tuple[float, float, float, float], v: tuple[float, float, float]
) -> tuple[float, float, float]:
    """v' = q v q*, for a unit quaternion q (normalized here)."""
    w, x, y, z = q_wxyz
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    vx, vy, vz = v
    # t = 2 (q_vec × v); v' = v + w t + q_vec × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )
