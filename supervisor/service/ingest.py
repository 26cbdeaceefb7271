"""Raw inputs → validated values → state arrays, in the decision loop's thread.

Each item is decoded with its drone's codec (JSON or ROS 2 CDR, bridged or on rmw_zenoh, whose
attachment, when a sample has one, must be well formed). A refused payload is counted
and logged by `Rejections`, marks the drone (or source) invalid, so that it is treated as stale
until its next valid input, and is reported to the sink as `Rejected`. Nothing here raises.
"""

from __future__ import annotations

from collections.abc import Sequence

from supervisor.core.inputs import Rejected, VelocityCommand
from supervisor.core.state import DetectionState, FleetState
from supervisor.service.config import FleetConfig
from supervisor.service.inbox import Item
from supervisor.service.rejections import Rejections
from supervisor.service.sink import DecisionSink
from supervisor.wire import json_codec, keys, rmw_zenoh, ros2
from supervisor.wire.errors import WireError

# Sources not in the config are accepted (their persons count); this many at most, so that a
# flood of made-up source ids cannot grow the state without bound.
MAX_UNCONFIGURED_SOURCES = 64
# An iteration's valid commands are written to the state together, once its inputs are all
# decoded: with at least this many, as one array write per field (`apply_command_rows`, ~0.3
# µs a command at 300 commands against ~1.5 for `apply_command` each); fewer, one by one.
APPLY_ROWS_MIN = 16


class Ingest:
    def __init__(
        self,
        config: FleetConfig,
        fleet: FleetState,
        detections: DetectionState,
        rejections: Rejections,
        sink: DecisionSink,
    ) -> None:
        self.fleet = fleet
        self.detections = detections
        self.rejections = rejections
        self.sink = sink
        self.max_future_ns = round(config.max_future_s * 1e9)
        self.json_drones = {d.id for d in config.drones if d.codec == "json"}
        self.codecs = {d.id: d.codec for d in config.drones if d.codec != "json"}
        self.ros_routes: dict[str, str] = {}  # ROS key -> drone id
        for d in config.drones:
            if d.codec == "ros2" and d.ros_namespace:
                self.ros_routes[keys.ros_odom(d.ros_namespace)] = d.id
                self.ros_routes[keys.ros_cmd_vel(d.ros_namespace)] = d.id
        self.rmw_keys: set[str] = set()  # the same CDR, with rmw_zenoh's attachments
        for d in config.drones:
            if d.codec == "rmw_zenoh" and d.ros_namespace:
                for key in (
                    keys.rmw_odom(d.domain_id, d.ros_namespace, d.distro),
                    keys.rmw_cmd_vel(d.domain_id, d.ros_namespace, d.distro),
                ):
                    self.ros_routes[key] = d.id
                    self.rmw_keys.add(key)
        # a configured JSON drone's keys -> its id, so an input needs no key parsing (ROS
        # routes keep precedence, as before)
        self.json_routes = {
            k: d
            for d in self.json_drones
            for k in (keys.pose(d), keys.cmd_vel(d))
            if k not in self.ros_routes
        }
        self.accepted = {"pose": 0, "cmd_vel": 0, "detections": 0}
        self.max_sources = len(config.sources) + MAX_UNCONFIGURED_SOURCES
        self.errors = 0  # inputs whose decoding raised something other than WireError
        # valid commands decoded but not yet written to the state: fleet row -> (command,
        # recv_ns), the newest per drone (see `_apply_commands`)
        self._commands: dict[int, tuple[VelocityCommand, int]] = {}

    def process(self, items: Sequence[Item]) -> list[int]:
        """Apply `items` in arrival order; the rows of drones that got a valid command."""
        served: list[int] = []
        try:
            for kind, key, payload, recv_ns, attachment in items:
                try:
                    if kind == "detections":
                        self._detections(key, payload, recv_ns)
                        continue
                    i = self._drone_input(kind, key, payload, recv_ns, attachment)
                except Exception as exc:  # a codec bug must cost one input, never the iteration
                    self.errors += 1
                    self.rejections.record(kind, key, "internal", f"{type(exc).__name__}", recv_ns)
                    continue
                if i is not None:
                    served.append(i)
        finally:
            self._apply_commands()
        return list(dict.fromkeys(served))

    def _apply_commands(self) -> None:
        """Write the valid commands held back by `process` to the state. Deferring them to the
        end of the items leaves the state as applying each in turn would: a command writes
        only its drone's command fields and validity, which no pose or detection reads or
        writes, except the drone's `invalid_reason`, which ends the same in either order (a
        refused command of a drone with one held back writes that one first)."""
        held = self._commands
        if not held:
            return
        self._commands = {}
        pairs = list(held.values())
        if len(held) >= APPLY_ROWS_MIN:
            try:
                self.fleet.apply_command_rows(
                    list(held),
                    [c.velocity_mps for c, _ in pairs],
                    [c.yaw_rate_rps for c, _ in pairs],
                    [c.stamp_ns if c.stamp_ns < r else r for c, r in pairs],  # apply_command's
                )
                return
            except Exception:  # a value the arrays refuse: found below, one by one
                pass
        for cmd, recv_ns in pairs:
            try:
                self.fleet.apply_command(cmd, recv_ns)
            except Exception as exc:  # a codec bug must cost one input, never the iteration
                self.errors += 1
                key = keys.cmd_vel(cmd.drone_id)
                self.rejections.record("cmd_vel", key, "internal", type(exc).__name__, recv_ns)

    def _refuse(
        self, kind: str, key: str, drone: str | None, src: str | None, e: WireError, now: int
    ) -> None:
        self.rejections.record(kind, key, e.field, str(e), now)
        self.sink.on_input("rejected", key, now, Rejected(key, drone, src, f"{kind}: {e}"))

    def _drone_input(
        self, kind: str, key: str, payload: bytes, recv_ns: int, attachment: bytes | None = None
    ) -> int | None:
        ros_id = None
        drone_id = self.json_routes.get(key)
        if drone_id is None:
            ros_id = self.ros_routes.get(key)
            drone_id = ros_id if ros_id is not None else keys.drone_id_of(key)
        if drone_id is None or drone_id not in self.fleet.index:
            self._refuse(kind, key, drone_id, None, WireError("key", "unknown drone"), recv_ns)
            return None
        if ros_id is None and drone_id not in self.json_drones:
            codec = self.codecs.get(drone_id, "ros2")
            err = WireError("key", f"this drone is configured for ROS 2 (codec = '{codec}')")
            self._refuse(kind, key, drone_id, None, err, recv_ns)
            return None
        try:
            if attachment is not None and key in self.rmw_keys:
                # its source time is not read: PX4 writes µs since boot there, not epoch ns
                rmw_zenoh.decode_attachment(attachment)
            if kind == "pose":
                pose = (
                    ros2.decode_odometry_pose(payload, drone_id, recv_ns, self.max_future_ns)
                    if ros_id is not None
                    else json_codec.decode_pose(payload, drone_id, recv_ns, self.max_future_ns)
                )
                self.fleet.apply_pose(pose, recv_ns)
                self.accepted["pose"] += 1
                self.sink.on_input("pose", key, recv_ns, pose)
                return None
            cmd = (
                ros2.decode_twist_command(payload, drone_id, recv_ns)
                if ros_id is not None
                else json_codec.decode_command(payload, drone_id, recv_ns, self.max_future_ns)
            )
        except WireError as e:
            if kind == "pose":
                self.fleet.reject_pose(drone_id, str(e))
            else:
                if self.fleet.index[drone_id] in self._commands:  # its valid one first
                    self._apply_commands()
                self.fleet.reject_command(drone_id, str(e))
            self._refuse(kind, key, drone_id, None, e, recv_ns)
            # a refused command is still answered (with a zero), like any command
            return None if kind == "pose" else self.fleet.index[drone_id]
        i = self.fleet.index[drone_id]
        self._commands[i] = (cmd, recv_ns)  # written to the state by `_apply_commands`
        self.accepted["cmd_vel"] += 1
        self.sink.on_input("cmd_vel", key, recv_ns, cmd)
        return i

    def _detections(self, key: str, payload: bytes, recv_ns: int) -> None:
        src = keys.source_id_of(key)
        if src is None or not keys.valid_id(src):
            self._refuse("detections", key, None, src, WireError("key", "bad source id"), recv_ns)
            return
        if src not in self.detections.index and len(self.detections.sources) >= self.max_sources:
            err = WireError("key", f"more than {MAX_UNCONFIGURED_SOURCES} unconfigured sources")
            self._refuse("detections", key, None, src, err, recv_ns)
            return
        try:
            frame = json_codec.decode_detections(payload, src, recv_ns, self.max_future_ns)
        except WireError as e:
            self.detections.reject(src)
            self._refuse("detections", key, None, src, e, recv_ns)
            return
        self.detections.apply(frame, recv_ns)
        self.accepted["detections"] += 1
        self.sink.on_input("detections", key, recv_ns, frame)
