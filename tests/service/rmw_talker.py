"""A stand-in for a ROS 2 node on rmw_zenoh, in plain zenoh: stdlib and zenoh only, nothing of
fleetsafe, so that what it puts on the wire comes from the reference note's formats
(/work/shared/ref/rmw_zenoh_px4.md), not from the code under test.

It joins like an rmw_zenoh node (liveliness tokens of its node and publishers), publishes
`/<ns>/odom` (nav_msgs/msg/Odometry) and `/<ns>/cmd_vel` (geometry_msgs/msg/Twist) on rmw_zenoh's
keys with the 33-byte attachment, listens on `/<ns>/cmd_vel_limited`, and prints one JSON object:
the limited Twists it got (with their attachments, hex) and the `@ros2_lv` tokens it saw.

    python rmw_talker.py --connect tcp/127.0.0.1:PORT --ns drone1 --domain 0 --commands 20
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
import threading
import time

import zenoh

TWIST = "geometry_msgs::msg::dds_::Twist_"
ODOMETRY = "nav_msgs::msg::dds_::Odometry_"
HASHES = {  # note §3.1
    TWIST: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    ODOMETRY: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
}
CDR_LE = b"\x00\x01\x00\x00"  # note §1.7


def data_key(domain: int, topic: str, dds_type: str, humble: bool) -> str:  # note §1.2
    return f"{domain}/{topic.strip('/')}/{dds_type}/" + (
        "TypeHashNotSupported" if humble else HASHES[dds_type]
    )


def twist(lin: tuple[float, float, float], ang: tuple[float, float, float]) -> bytes:
    return CDR_LE + struct.pack("<6d", *lin, *ang)


def cdr_string(buf: bytearray, text: str) -> None:
    buf.extend(b"\x00" * (-len(buf) % 4))
    data = text.encode() + b"\x00"
    buf.extend(struct.pack("<I", len(data)) + data)


def odometry(stamp_ns: int, x: float) -> bytes:
    body = bytearray(struct.pack("<iI", *divmod(stamp_ns, 1_000_000_000)))
    cdr_string(body, "map")
    cdr_string(body, "base_link")
    body.extend(b"\x00" * (-len(body) % 8))
    body.extend(struct.pack("<7d", x, 0.0, 1.2, 0.0, 0.0, 0.0, 1.0))  # position, q (x,y,z,w)
    body.extend(struct.pack("<36d", *([0.0] * 36)))
    body.extend(struct.pack("<6d", *([0.0] * 6)))
    body.extend(struct.pack("<36d", *([0.0] * 36)))
    return CDR_LE + bytes(body)


class Publisher:
    """An rmw_zenoh-style publisher: its token, a GID, attachments with seq 1, 2, ..."""

    def __init__(self, s: zenoh.Session, key: str, token: str) -> None:
        self.pub = s.declare_publisher(key)
        self.token = s.liveliness().declare_token(token)
        # rmw_zenoh hashes the token with XXH3-128; any stable 16 bytes serve this stand-in
        self.gid = hashlib.blake2b(token.encode(), digest_size=16).digest()
        self.seq = 0

    def put(self, payload: bytes) -> None:
        self.seq += 1
        att = struct.pack("<qqB16s", self.seq, time.time_ns(), 16, self.gid)  # note §1.6
        self.pub.put(payload, attachment=att)

    def close(self) -> None:
        self.token.undeclare()
        self.pub.undeclare()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--ns", default="drone1")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--humble", action="store_true")
    ap.add_argument("--commands", type=int, default=20)
    ap.add_argument("--vx", type=float, default=8.0)
    ap.add_argument("--timeout", type=float, default=10.0)
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')  # rmw_zenoh's session default (note §1.8)
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    got: list[dict[str, object]] = []
    lock = threading.Lock()

    def on_limited(sample: zenoh.Sample) -> None:
        att = sample.attachment
        with lock:
            got.append(
                {
                    "twist": list(struct.unpack_from("<6d", sample.payload.to_bytes(), 4)),
                    "header": sample.payload.to_bytes()[:4].hex(),
                    "attachment": None if att is None else att.to_bytes().hex(),
                }
            )

    with zenoh.open(conf) as s:
        zid = str(s.info.zid())
        lv = f"@ros2_lv/{a.domain}/{zid}/0"
        node = s.liveliness().declare_token(f"{lv}/0/NN/%/%/talker")
        qos = "::,7:,:,:,,"
        h = "TypeHashNotSupported" if a.humble else None
        ns = a.ns.replace("/", "%")
        pubs = {}
        for eid, (topic, t) in enumerate((("odom", ODOMETRY), ("cmd_vel", TWIST)), start=10):
            key = data_key(a.domain, f"/{a.ns}/{topic}", t, a.humble)
            token = f"{lv}/{eid}/MP/%/%/talker/%{ns}%{topic}/{t}/{h or HASHES[t]}/{qos}"
            pubs[topic] = Publisher(s, key, token)
        limited = data_key(a.domain, f"/{a.ns}/cmd_vel_limited", TWIST, a.humble)
        sub = s.declare_subscriber(limited, on_limited)
        time.sleep(0.5)  # routes settle
        deadline = time.monotonic() + a.timeout
        sent = 0
        while time.monotonic() < deadline:
            with lock:  # answered: a reply that moves (a zero is a hover/zero answer)
                if sum(1 for m in got if any(m["twist"])) >= a.commands:  # type: ignore[arg-type]
                    break
            if sent < 3 * a.commands:  # a command answered with a zero is sent again
                pubs["odom"].put(odometry(time.time_ns(), 0.0))
                pubs["cmd_vel"].put(twist((a.vx, 0.0, 0.0), (0.0, 0.0, 0.3)))
                sent += 1
            time.sleep(0.02)
        tokens = sorted(
            str(r.ok.key_expr)
            for r in s.liveliness().get(f"@ros2_lv/{a.domain}/**", timeout=2.0)
            if r.ok is not None
        )
        sub.undeclare()
        for p in pubs.values():
            p.close()
        node.undeclare()
    with lock:
        print(json.dumps({"sent": sent, "limited": got, "tokens": tokens, "zid": zid}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
