"""ROS 2 nodes on rmw_zenoh (`rmw_zenoh_cpp`) without a bridge: keys, attachments, tokens.

Formats from /work/shared/ref/rmw_zenoh_px4.md (rmw_zenoh's `liveliness_utils.cpp`,
`attachment_helpers.cpp`, `qos.cpp`); the payload is the same CDR as the bridge's (cdr.py).

Data key: `<domain>/<topic without its leading and trailing '/'>/<dds type>/<type hash>`, where
the DDS type is `pkg::msg::dds_::Type_` and the hash `RIHS01_<sha256 hex>` (Iron and later) or
`TypeHashNotSupported` (Humble). Subscribers use the exact key, so a wrong type name or hash
never matches.

Attachment, on every sample (rmw_zenoh drops samples without one), 33 bytes:
`int64 LE sequence` (1, 2, ... per publisher) ‖ `int64 LE source time` ‖ `0x10` ‖ `16-byte GID`.
rmw_zenoh's source time is epoch ns; PX4's is µs since boot, so it is never read as a stamp.

Liveliness tokens (what `ros2 node list` / `ros2 topic info -v` read), every `/` inside a chunk
mangled to `%`:
    node      @ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>
    endpoint  @ros2_lv/<domain>/<zid>/<nid>/<eid>/<MP|MS>/<enclave>/<namespace>/<node>/
              <topic>/<dds type>/<type hash>/<qos>
The GID of an endpoint is XXH3-128 of its token (low 64 bits LE, then high 64 bits LE).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Literal

import xxhash

from supervisor.wire.errors import WireError

Distro = Literal["humble", "jazzy", "kilted", "rolling"]
DISTROS: tuple[Distro, ...] = ("humble", "jazzy", "kilted", "rolling")
MAX_DOMAIN_ID = 232  # ROS_DOMAIN_ID range (also PX4's ZENOH_DOMAIN_ID)

TWIST = "geometry_msgs::msg::dds_::Twist_"
ODOMETRY = "nav_msgs::msg::dds_::Odometry_"
# rosidl RIHS01 hashes (the note's §3.1: Jazzy's share/*.json, reproduced from the definitions;
# unchanged since Iron)
TYPE_HASHES = {
    TWIST: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    ODOMETRY: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
}
HASH_NOT_SUPPORTED = "TypeHashNotSupported"  # Humble: rosidl has no type hashes

ATTACHMENT = struct.Struct("<qqB16s")
GID_SIZE = 16
LIVELINESS = "@ros2_lv"
_LEGACY_ATTACHMENT = b"\x0fsequence_number"  # zenoh-ext labelled form, rmw_zenoh <= 0.2.3


def type_hash(dds_type: str, distro: Distro) -> str:
    return HASH_NOT_SUPPORTED if distro == "humble" else TYPE_HASHES[dds_type]


def topic_key(domain_id: int, topic: str, dds_type: str, hash_chunk: str) -> str:
    """The data key of `topic` (a fully qualified ROS name, e.g. `/drone1/cmd_vel`)."""
    name = topic[1:] if topic.startswith("/") else topic
    name = name[:-1] if name.endswith("/") else name
    return f"{domain_id}/{name}/{dds_type}/{hash_chunk}"


# ---------------------------------------------------------------- attachments


@dataclass(frozen=True, slots=True)
class Attachment:
    sequence: int
    source_time: int  # rmw_zenoh: ns since the UNIX epoch; PX4: µs since its boot
    gid: bytes


def encode_attachment(sequence: int, source_time_ns: int, gid: bytes) -> bytes:
    if len(gid) != GID_SIZE:
        raise ValueError(f"a GID has {GID_SIZE} bytes, not {len(gid)}")
    return ATTACHMENT.pack(sequence, source_time_ns, GID_SIZE, gid)


def decode_attachment(raw: bytes) -> Attachment:
    """The 33-byte attachment of an rmw_zenoh (>= Jazzy 0.2.4, Humble 0.1.2) or PX4 sample."""
    if raw.startswith(_LEGACY_ATTACHMENT):
        raise WireError(
            "attachment", "labelled (pre-0.2.4 rmw_zenoh) format is not supported: upgrade"
        )
    if len(raw) != ATTACHMENT.size:
        raise WireError("attachment", f"{len(raw)} bytes; rmw_zenoh's has {ATTACHMENT.size}")
    seq, stamp, gid_size, gid = ATTACHMENT.unpack(raw)
    if gid_size != GID_SIZE:
        raise WireError("attachment.gid", f"length byte {gid_size}, expected {GID_SIZE}")
    if seq < 1:
        raise WireError("attachment.sequence_number", f"{seq}: sequences start at 1")
    return Attachment(seq, stamp, gid)


class AttachmentSource:
    """The attachments of one publisher: its GID, and a sequence 1, 2, 3, ... (one per put)."""

    def __init__(self, gid: bytes) -> None:
        if len(gid) != GID_SIZE:
            raise ValueError(f"a GID has {GID_SIZE} bytes, not {len(gid)}")
        self.gid = gid
        self.sequence = 0

    def next(self, now_ns: int) -> bytes:
        self.sequence += 1
        return ATTACHMENT.pack(self.sequence, now_ns, GID_SIZE, self.gid)


def gid_of(token_key: str) -> bytes:
    """rmw_zenoh's GID of the entity whose liveliness token is `token_key`."""
    digest = xxhash.xxh3_128_digest(token_key.encode())  # big endian: high64 ‖ low64
    return digest[8:][::-1] + digest[:8][::-1]


# ---------------------------------------------------------------- liveliness tokens

# rmw/types.h enums, as rmw_zenoh writes them
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
_DEFAULT_DEPTH = 42


@dataclass(frozen=True, slots=True)
class Qos:
    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10


def qos_chunk(q: Qos) -> str:
    """rmw_zenoh's `qos_to_keyexpr`: a field equal to its default (RELIABLE, VOLATILE,
    KEEP_LAST, depth 42, infinite durations, AUTOMATIC liveliness) is left empty."""
    rel = "" if q.reliability == RELIABLE else str(q.reliability)
    dur = "" if q.durability == VOLATILE else str(q.durability)
    hist = "" if q.history == KEEP_LAST else str(q.history)
    depth = "" if q.depth == _DEFAULT_DEPTH else str(q.depth)
    return f"{rel}:{dur}:{hist},{depth}:,:,:,,"


def mangle(name: str) -> str:
    return name.replace("/", "%")


@dataclass(frozen=True, slots=True)
class Node:
    domain_id: int
    zid: str  # str(session.info.zid())
    node_id: int
    name: str
    namespace: str = "/"
    enclave: str = "/"

    def _prefix(self, entity_id: int, kind: str) -> str:
        return (
            f"{LIVELINESS}/{self.domain_id}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
            f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}"
        )

    def token(self) -> str:
        return self._prefix(self.node_id, "NN")

    def endpoint_token(
        self, entity_id: int, kind: Literal["MP", "MS"], topic: str, dds_type: str,
        hash_chunk: str, qos: Qos,
    ) -> str:  # fmt: skip
        return (
            f"{self._prefix(entity_id, kind)}/{mangle(topic)}/{dds_type}/"
            f"{mangle(hash_chunk)}/{qos_chunk(qos)}"
        )
