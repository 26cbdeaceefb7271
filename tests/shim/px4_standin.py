"""A STAND-IN for PX4's `zenoh` module (PX4 v1.17+), on plain zenoh: not PX4, a test double.

It does what /work/shared/ref/rmw_zenoh_px4.md (§2.2-2.8) says PX4's module does, and imports
nothing of fleetsafe (its formats are written here from the note, so it cross-checks the
shim's codec rather than reusing it):

- a zenoh **client** of the vehicle's router (`--connect`), as PX4's zenoh-pico is;
- liveliness tokens as PX4 declares them: node `@ros2_lv/0/<zid>/0/0/NN/%/%/px4_<guid>` (domain
  0 whatever ZENOH_DOMAIN_ID is), endpoints with node id 0, entity id 11, QoS `::,7:,:,:,,`;
- subscribes on the exact keys `<domain>/fmu/in/{trajectory_setpoint,offboard_control_mode}/
  px4_msgs::msg::dds_::<Type>_/<hash>`; a payload under 4 bytes or over the message + 16 is
  refused (PX4's "rx invalid size"), the 4-byte header skipped unread, the timestamp ignored;
- the offboard rule (offboard.md, COM_OF_LOSS_T): once the velocity heartbeat has been seen for
  more than 1 s it engages offboard (as the operator's switch would) and flies the LAST velocity
  setpoint for as long as the heartbeat continues, even when setpoints stop (PX4 does exactly
  that); a heartbeat gap over `--offboard-loss-s` (COM_OF_LOSS_T, default 1.0 s) is the
  offboard-loss failsafe: it holds (zero velocity) and stays there, as PX4 does until the
  operator re-engages;
- publishes VehicleOdometry (NED, µs since its own boot, with the 12 trailing bytes of PX4's
  CDR safety margin and a 33-byte attachment stamped in µs since boot) at `--odometry-hz`,
  integrating the velocity it flies.

Events go to stdout as JSON lines with `t_ns` = CLOCK_MONOTONIC (comparable across processes
on one Linux host): ready, setpoint (whenever the commanded velocity changes), offboard,
failsafe, stale_setpoint_held (heartbeats still arriving 0.5 s after the last setpoint: the
hazard, PX4 flying a stale velocity),
and on SIGTERM a summary.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import struct
import sys
import threading
import time

import zenoh

HASHES = {  # rmw_zenoh_px4.md §3.1
    "TrajectorySetpoint": "RIHS01_9a7deb0cb7db5e52b441169a284b90188c4efdf06b302d55cb1db33ca0358c1a",
    "OffboardControlMode": (
        "RIHS01_e87463f252f320d2f197d1feadd643b8645e5ef53a2b158dccfdf11372e00f9f"
    ),
    "VehicleCommand": "RIHS01_1f0ab537807e2e20e04826633ea2c52e5431bea8eb0187152ff23bd07f1dd30b",
    "VehicleOdometry": "RIHS01_4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817",
}
TOPICS = {
    "TrajectorySetpoint": ("MS", "fmu/in/trajectory_setpoint"),
    "OffboardControlMode": ("MS", "fmu/in/offboard_control_mode"),
    "VehicleCommand": ("MS", "fmu/in/vehicle_command"),
    "VehicleOdometry": ("MP", "fmu/out/vehicle_odometry"),
}
SETPOINT = struct.Struct("<Q3f3f3f3fff")  # 64 bytes
MODE = struct.Struct("<Q7?")  # 15 bytes
ODOMETRY = struct.Struct("<QQB3x3f4fB3x3f3f3f3f3fBb")  # 114 bytes
CDR_SAFETY_MARGIN = 12
ENGAGE_AFTER_NS = 1_000_000_000  # "only after receiving the signal for more than a second"
STALE_SETPOINT_NS = 500_000_000


class StandIn:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.lock = threading.Lock()
        self.boot_ns = time.monotonic_ns() - 3_600_000_000_000  # "booted" an hour ago
        self.mode = "manual"  # manual -> offboard -> failsafe
        self.signal_since: int | None = None
        self.last_hb: int | None = None
        self.last_sp: int | None = None
        self.velocity = (0.0, 0.0, 0.0)  # the setpoint held (NED)
        self.yawspeed = 0.0
        self.flying = (0.0, 0.0, 0.0)
        self.position = [0.0, 0.0, -1.0]
        self.counts = {"setpoints": 0, "heartbeats": 0, "refused": 0, "odometry": 0}
        self.max_hb_gap_ns = 0
        self.stale_reported = False

    def emit(self, event: str, **fields: object) -> None:
        print(json.dumps({"event": event, "t_ns": time.monotonic_ns(), **fields}), flush=True)

    def topic(self, name: str) -> str:
        """The ROS topic without its leading '/': `[<ns>/]fmu/in/...`."""
        prefix = f"{self.args.namespace.strip('/')}/" if self.args.namespace else ""
        return prefix + TOPICS[name][1]

    def type_hash(self, name: str) -> str:
        return str(self.args.hash.get(name, HASHES[name]))

    def key(self, name: str) -> str:
        dds_type = f"px4_msgs::msg::dds_::{name}_"
        return f"{self.args.domain}/{self.topic(name)}/{dds_type}/{self.type_hash(name)}"

    def on_setpoint(self, sample: zenoh.Sample) -> None:
        raw = sample.payload.to_bytes()
        if not 4 + SETPOINT.size <= len(raw) <= 4 + SETPOINT.size + CDR_SAFETY_MARGIN:
            self.counts["refused"] += 1
            return
        v = SETPOINT.unpack_from(raw, 4)
        velocity, yawspeed = (v[4], v[5], v[6]), v[14]
        now = time.monotonic_ns()
        with self.lock:
            self.counts["setpoints"] += 1
            self.last_sp = now
            self.stale_reported = False
            changed = (velocity, yawspeed) != (self.velocity, self.yawspeed)
            self.velocity, self.yawspeed = velocity, yawspeed
        if changed or self.counts["setpoints"] == 1:
            position_nan = all(math.isnan(x) for x in v[1:4])
            self.emit("setpoint", velocity_ned=velocity, yawspeed=yawspeed,
                      position_nan=position_nan, key=str(sample.key_expr))  # fmt: skip

    def on_mode(self, sample: zenoh.Sample) -> None:
        raw = sample.payload.to_bytes()
        if not 4 + MODE.size <= len(raw) <= 4 + MODE.size + CDR_SAFETY_MARGIN:
            self.counts["refused"] += 1
            return
        flags = MODE.unpack_from(raw, 4)[1:]
        if not flags[1]:  # only velocity control is modelled here
            self.counts["refused"] += 1
            return
        now = time.monotonic_ns()
        with self.lock:
            self.counts["heartbeats"] += 1
            if self.last_hb is not None and self.mode == "offboard":
                self.max_hb_gap_ns = max(self.max_hb_gap_ns, now - self.last_hb)
            if self.signal_since is None or now - (self.last_hb or now) > self.loss_ns:
                self.signal_since = now
            self.last_hb = now

    @property
    def loss_ns(self) -> int:
        return round(self.args.offboard_loss_s * 1e9)

    def step(self, now: int, dt_s: float) -> None:
        with self.lock:
            hb_fresh = self.last_hb is not None and now - self.last_hb <= self.loss_ns
            if self.mode == "manual" and hb_fresh and self.signal_since is not None:
                if now - self.signal_since > ENGAGE_AFTER_NS:
                    self.mode = "offboard"
                    self.emit("offboard")
            elif self.mode == "offboard" and not hb_fresh:
                self.mode = "failsafe"
                self.emit("failsafe", last_heartbeat_ns=self.last_hb, last_setpoint_ns=self.last_sp,
                          velocity_ned=self.velocity)  # fmt: skip
            if self.mode == "offboard":
                self.flying = self.velocity  # the last setpoint, however old
                # the hazard: heartbeats still arriving well after the last setpoint
                stale = self.last_hb is not None and self.last_hb - (self.last_sp or 0) > (
                    STALE_SETPOINT_NS
                )
                if stale and not self.stale_reported:
                    self.stale_reported = True
                    self.emit("stale_setpoint_held", velocity_ned=self.velocity)
            else:
                self.flying = (0.0, 0.0, 0.0)
            for i in range(3):
                self.position[i] += self.flying[i] * dt_s

    def odometry(self, now: int) -> bytes:
        t_us = (now - self.boot_ns) // 1000
        body = ODOMETRY.pack(
            t_us, t_us, 1, *self.position, *self.args.q, 1, *self.flying, 0.0, 0.0, 0.0,
            *([0.01] * 9), 0, 0,
        )  # fmt: skip
        return b"\x00\x01\x00\x00" + body + bytes(CDR_SAFETY_MARGIN)

    def run(self) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/endpoints", json.dumps([self.args.connect]))
        stop = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        with zenoh.open(conf) as session:
            zid = str(session.info.zid())
            node = f"px4_{self.args.guid}"
            tokens = []
            if not self.args.no_liveliness:
                lv = session.liveliness()
                tokens.append(lv.declare_token(f"@ros2_lv/0/{zid}/0/0/NN/%/%/{node}"))
                for name, (kind, _) in TOPICS.items():
                    mangled = self.topic(name).replace("/", "%")
                    tokens.append(lv.declare_token(
                        f"@ros2_lv/{self.args.domain}/{zid}/0/11/{kind}/%/%/{node}/%{mangled}/"
                        f"px4_msgs::msg::dds_::{name}_/{self.type_hash(name)}/::,7:,:,:,,"
                    ))  # fmt: skip
            subs = [
                session.declare_subscriber(self.key("TrajectorySetpoint"), self.on_setpoint),
                session.declare_subscriber(self.key("OffboardControlMode"), self.on_mode),
            ]
            odometry = session.declare_publisher(self.key("VehicleOdometry"))
            gid = bytes.fromhex(self.args.guid)
            self.emit("ready", zid=zid, keys=[str(s.key_expr) for s in subs])
            period_ns = round(1e9 / self.args.odometry_hz)
            last = time.monotonic_ns()
            seq = 0
            while not stop.is_set():
                now = time.monotonic_ns()
                self.step(now, (now - last) / 1e9)
                last = now
                seq += 1
                attachment = struct.pack("<qqB16s", seq, (now - self.boot_ns) // 1000, 16, gid)
                odometry.put(self.odometry(now), attachment=attachment)
                self.counts["odometry"] += 1
                stop.wait(period_ns / 1e9)
            self.emit("summary", mode=self.mode, max_heartbeat_gap_ms=self.max_hb_gap_ns / 1e6,
                      **self.counts)  # fmt: skip
            for entity in [*subs, *tokens]:
                entity.undeclare()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--connect", required=True, help="the vehicle router's endpoint")
    parser.add_argument("--domain", type=int, default=0, help="ZENOH_DOMAIN_ID")
    parser.add_argument("--namespace", default="", help="topic prefix (PX4_UXRCE_DDS_NS)")
    parser.add_argument("--guid", default="aabbcc00000000000000000000000000")
    parser.add_argument("--offboard-loss-s", type=float, default=1.0, help="COM_OF_LOSS_T")
    parser.add_argument("--odometry-hz", type=float, default=50.0)
    parser.add_argument("--q", type=float, nargs=4, default=[1.0, 0.0, 0.0, 0.0])
    parser.add_argument("--no-liveliness", action="store_true", help="ZENOH_RMW_LIVELINESS=n")
    parser.add_argument(
        "--hash", action="append", default=[], help="TYPE=CHUNK: another type hash chunk"
    )
    args = parser.parse_args()
    args.hash = dict(h.split("=", 1) for h in args.hash)
    StandIn(args).run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
