"""PX4 over its own zenoh client (PX4 v1.17+ `zenoh` module): the shim's `px4-zenoh` adapter.

The shim holds two zenoh sessions. The fleet session (node.py's) brings the sealed limited
commands in and takes this vehicle's pose out on `fleetsafe/drone/<id>/pose`. The vehicle
session reaches the vehicle's own router on the companion computer (PX4 is a zenoh-pico client
of it) and carries px4_msgs in rmw_zenoh's format (supervisor/wire/px4_msgs.py):

    out  <domain>/[<ns>/]fmu/in/trajectory_setpoint     velocity only (NED), every tick
    out  <domain>/[<ns>/]fmu/in/offboard_control_mode   velocity=true, every tick, after it
    in   <domain>/[<ns>/]fmu/out/vehicle_odometry       -> the fleet pose (world frame, epoch ns)

PX4 raises no failsafe while the offboard heartbeat continues, even when setpoints stop: it
flies the last velocity. So the heartbeat is never sent on its own. Each tick puts the
setpoint, and only if that put succeeded puts the heartbeat; nothing else sends it (no timer,
no thread). The heartbeat therefore stops with the stream, whatever stops the stream: a tick
loop that stalls or dies (the process killed or hung), a failed put, or a deliberate release.
The adapter releases (sends neither) while
- the fleet session has had no router or peer for `fleet_loss_ms` (the supervisors cannot see
  or command the drone): `fleet_link_lost`;
- more than one PX4 node reads this setpoint key (one put would move several vehicles):
  `shared_vehicle_keys`;
- the vehicle's type hash for a message is not the layout encoded here (see px4_graph.py).
Then PX4's own offboard-loss failsafe (`COM_OF_LOSS_T`, then `COM_OBL_RC_ACT`) takes over. On
TTL expiry the shim's tick is a hover: zero velocity and yaw rate, still streamed with the
heartbeat, so PX4 stays in offboard and holds still while the fleet link is up.

The pose: px4_pose.py. The attachments sent here carry epoch ns as rmw_zenoh's do (PX4 ignores
them). Frames: px4.py (world -> NED) and frames.py.
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import time
from collections.abc import Callable
from typing import Any

import zenoh

from supervisor.shim.px4 import world_to_ned
from supervisor.shim.px4_graph import VehicleGraph
from supervisor.shim.px4_pose import OdometryToPose
from supervisor.wire import keys as wire_keys
from supervisor.wire import px4_msgs as px4
from supervisor.wire import rmw_zenoh as rmw

log = logging.getLogger("fleetsafe.shim.px4_zenoh")

NOT_STARTED = "not_started"
FLEET_LINK_LOST = "fleet_link_lost"
SHARED_VEHICLE_KEYS = "shared_vehicle_keys"
SETPOINT_FAILED = "setpoint_failed"
VEHICLE_SESSION_FAILED = "vehicle_session_failed"
TYPE_HASH = "type_hash"
# PX4 reads with RELIABLE, KEEP_LAST 7 (its tokens' QoS); the newest setpoint is all that matters
_QOS = rmw.Qos(depth=1)
_ENTITY_IDS = {px4.TRAJECTORY_SETPOINT: 1, px4.OFFBOARD_CONTROL_MODE: 2, px4.VEHICLE_ODOMETRY: 3}


def node_name(drone_id: str) -> str:
    """A ROS node name for this shim (letters, digits and underscores)."""
    return "fleetsafe_shim_" + re.sub(r"[^A-Za-z0-9_]", "_", drone_id)


class _Publisher:
    """One px4_msgs publisher on its exact key, with its rmw_zenoh token and attachments."""

    def __init__(self, session: zenoh.Session, node: rmw.Node, dds_type: str, topic: str,
                 type_hash: str, domain_id: int) -> None:  # fmt: skip
        self.key = rmw.topic_key(domain_id, topic, dds_type, type_hash)
        token = node.endpoint_token(_ENTITY_IDS[dds_type], "MP", topic, dds_type, type_hash, _QOS)
        self._token = session.liveliness().declare_token(token)
        self._pub = session.declare_publisher(self.key)
        self._attachments = rmw.AttachmentSource(rmw.gid_of(token))

    def put(self, payload: bytes, wall_ns: int) -> None:
        self._pub.put(payload, attachment=self._attachments.next(wall_ns))

    def undeclare(self) -> None:
        for entity in (self._pub, self._token):
            with contextlib.suppress(zenoh.ZError):  # already gone (session closing)
                entity.undeclare()


class Px4ZenohAdapter:
    """Streams velocity setpoints and the offboard heartbeat to PX4 over the vehicle session."""

    def __init__(
        self,
        drone_id: str,
        fleet: zenoh.Session,
        vehicle: zenoh.Session,
        *,
        domain_id: int = 0,
        namespace: str = "",
        world_yaw_rad: float = 0.0,
        fleet_loss_ms: float = 500.0,
        discovery_s: float = 1.0,
        trust_type_hashes: bool = False,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.drone_id = drone_id
        self._fleet = fleet
        self._vehicle = vehicle
        self.domain_id = domain_id
        self._prefix = f"/{namespace.strip('/')}" if namespace.strip("/") else ""
        self.world_yaw_rad = world_yaw_rad
        self.fleet_loss_ns = round(fleet_loss_ms * 1e6)
        self._monotonic_ns = monotonic_ns
        self._wall_ns = wall_ns
        self._node = rmw.Node(domain_id, str(vehicle.info.zid()), 0, node_name(drone_id))
        self._node_token = vehicle.liveliness().declare_token(self._node.token())
        self.graph = VehicleGraph(domain_id, trust_type_hashes)
        # the tokens already there, then every change (history=True may repeat some: harmless)
        tokens = f"{rmw.LIVELINESS}/{domain_id}/**"
        for reply in vehicle.liveliness().get(tokens, timeout=discovery_s):
            if reply.ok is not None:
                self.graph.on_token(str(reply.ok.key_expr), True)
        self._graph_sub = vehicle.liveliness().declare_subscriber(
            tokens, self._on_token, history=True
        )
        self._pose_pub = fleet.declare_publisher(wire_keys.pose(drone_id))
        self._publishers: dict[str, _Publisher] = {}
        self._odometry_sub: Any = None
        self._odometry_key: str | None = None
        self.pose = OdometryToPose(self._pose_pub.put, world_yaw_rad,
                                   monotonic_ns=monotonic_ns, wall_ns=wall_ns)  # fmt: skip
        self._last_fleet_link_ns: int | None = None
        self.release_reason: str | None = NOT_STARTED
        self.releases = 0
        self.setpoints_sent = 0
        self.heartbeats_sent = 0
        self.heartbeat_failures = 0
        self.type_hash_sources: dict[str, str] = {}
        self._closed = False
        self._rekey()

    # ------------------------------------------------------------ discovery and keys

    def topic(self, dds_type: str) -> str:
        return self._prefix + px4.TOPICS[dds_type]

    def _on_token(self, sample: zenoh.Sample) -> None:
        self.graph.on_token(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    def _resolve(self, dds_type: str, kind: str) -> str | None:
        r = self.graph.resolve(kind, self.topic(dds_type), dds_type, px4.TYPE_HASHES[dds_type])
        self.type_hash_sources[dds_type] = r.source
        return r.type_hash

    def _rekey(self) -> str | None:
        """Declare each endpoint on the key the vehicle uses; the reason not to stream, if any."""
        reason = None
        for dds_type in (px4.TRAJECTORY_SETPOINT, px4.OFFBOARD_CONTROL_MODE):
            type_hash = self._resolve(dds_type, "MS")
            current = self._publishers.get(dds_type)
            wanted = None if type_hash is None else self._key(dds_type, type_hash)
            if current is not None and current.key != wanted:
                current.undeclare()
                del self._publishers[dds_type]
            if type_hash is None:
                reason = f"{TYPE_HASH}: {self.type_hash_sources[dds_type]}"
            elif dds_type not in self._publishers:
                self._publishers[dds_type] = _Publisher(
                    self._vehicle, self._node, dds_type, self.topic(dds_type), type_hash,
                    self.domain_id,
                )  # fmt: skip
        type_hash = self._resolve(px4.VEHICLE_ODOMETRY, "MP")
        wanted = None if type_hash is None else self._key(px4.VEHICLE_ODOMETRY, type_hash)
        if wanted != self._odometry_key:
            if self._odometry_sub is not None:
                self._odometry_sub.undeclare()
                self._odometry_sub = None
            if wanted is not None:
                self._odometry_sub = self._vehicle.declare_subscriber(wanted, self.pose.on_sample)
            self._odometry_key = wanted
        return reason

    def _key(self, dds_type: str, type_hash: str) -> str:
        return rmw.topic_key(self.domain_id, self.topic(dds_type), dds_type, type_hash)

    # ------------------------------------------------------------ the stream

    def _fleet_link_up(self, now_ns: int) -> bool:
        if self._fleet.info.routers_zid() or self._fleet.info.peers_zid():
            self._last_fleet_link_ns = now_ns
        last = self._last_fleet_link_ns
        return last is not None and now_ns - last <= self.fleet_loss_ns

    def _hold_reason(self, now_ns: int) -> str | None:
        if not self._fleet_link_up(now_ns):
            return FLEET_LINK_LOST
        try:
            reason = self._rekey()
        except zenoh.ZError as exc:
            return f"{VEHICLE_SESSION_FAILED}: {exc}"
        if reason is not None:
            return reason
        readers = self._setpoint_readers()
        if len(readers) > 1:
            return f"{SHARED_VEHICLE_KEYS}: {len(readers)} PX4 nodes read the setpoints"
        return None

    def _setpoint_readers(self) -> set[str]:
        """The PX4 nodes whose tokens say they read this shim's setpoint topic."""
        ts = px4.TRAJECTORY_SETPOINT
        return self.graph.vehicles("MS", self.topic(ts), ts)

    def _release(self, reason: str) -> None:
        if self.release_reason != reason:
            log.error("offboard heartbeat stopped (PX4's offboard-loss failsafe follows): %s",
                      reason)  # fmt: skip
            self.release_reason = reason
            self.releases += 1

    def _stream(self, velocity_ned_mps: tuple[float, float, float], yawspeed_rps: float,
                now_ns: int) -> None:  # fmt: skip
        if self._closed:
            return
        reason = self._hold_reason(now_ns)
        if reason is None and not all(map(math.isfinite, (*velocity_ned_mps, yawspeed_rps))):
            reason = f"{SETPOINT_FAILED}: non-finite setpoint {velocity_ned_mps} {yawspeed_rps}"
        if reason is not None:
            self._release(reason)
            return
        wall = self._wall_ns()
        try:
            self._publishers[px4.TRAJECTORY_SETPOINT].put(
                px4.encode_velocity_setpoint(velocity_ned_mps, yawspeed_rps), wall
            )
        except (zenoh.ZError, KeyError) as exc:
            self._release(f"{SETPOINT_FAILED}: {exc}")
            # declared afresh on the next tick; until a setpoint goes out, no heartbeat does
            failed = self._publishers.pop(px4.TRAJECTORY_SETPOINT, None)
            if failed is not None:
                failed.undeclare()
            return
        self.setpoints_sent += 1
        # the heartbeat only ever follows a setpoint that went out in this same tick
        try:
            self._publishers[px4.OFFBOARD_CONTROL_MODE].put(px4.encode_offboard_velocity_mode(),
                                                            wall)  # fmt: skip
        except (zenoh.ZError, KeyError) as exc:
            self.heartbeat_failures += 1
            log.warning("offboard heartbeat not sent: %s", exc)
            return
        self.heartbeats_sent += 1
        if self.release_reason is not None:
            level = logging.INFO if self.release_reason == NOT_STARTED else logging.WARNING
            log.log(level, "streaming setpoints and the offboard heartbeat (was: %s)",
                    self.release_reason)  # fmt: skip
            self.release_reason = None

    def send_velocity(
        self, velocity_mps: tuple[float, float, float], yaw_rate_rps: float, now_ns: int
    ) -> None:
        velocity_ned, yawspeed = world_to_ned(velocity_mps, yaw_rate_rps, self.world_yaw_rad)
        self._stream(velocity_ned, yawspeed, now_ns)

    def hover(self, now_ns: int) -> None:
        self._stream((0.0, 0.0, 0.0), 0.0, now_ns)

    # ------------------------------------------------------------ status and close

    def status(self) -> dict[str, object]:
        return {
            "kind": "px4-zenoh",
            "streaming": self.release_reason is None,
            "release_reason": self.release_reason,
            "releases": self.releases,
            "setpoints_sent": self.setpoints_sent,
            "heartbeats_sent": self.heartbeats_sent,
            "heartbeat_failures": self.heartbeat_failures,
            "setpoint_key": getattr(self._publishers.get(px4.TRAJECTORY_SETPOINT), "key", None),
            "odometry_key": self._odometry_key,
            "type_hash_sources": dict(self.type_hash_sources),
            "px4_nodes_reading_setpoints": len(self._setpoint_readers()),
            **self.pose.status(),
        }

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for pub in self._publishers.values():
            pub.undeclare()
        for entity in (self._odometry_sub, self._graph_sub, self._node_token, self._pose_pub):
            if entity is not None:
                with contextlib.suppress(zenoh.ZError):
                    entity.undeclare()
