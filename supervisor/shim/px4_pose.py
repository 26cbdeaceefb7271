"""PX4's VehicleOdometry to the fleet pose: world frame (z up), epoch nanoseconds, JSON.

The fleet pose is the JSON drone contract's `{"stamp_ns", "position_m", "orientation_wxyz",
"velocity_mps"}` on `fleetsafe/drone/<id>/pose`. Position NED (or FRD) and the attitude body
FRD -> NED are turned into the world frame (frames.py); the velocity may come in NED, FRD or
body FRD. PX4's stamp, µs since its boot, is mapped to epoch ns (boot_clock.py) with the
sample's attachment time (its publication, µs since boot) against its arrival, and is never
later than the arrival. Odometry PX4 marks invalid (NaN), in an unknown frame or too short is
refused and counted by field, so that the supervisor sees the pose go stale.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from supervisor.shim.boot_clock import BootClock
from supervisor.shim.frames import attitude_to_world, ned_to_world, rotate
from supervisor.wire import px4_msgs as px4
from supervisor.wire import rmw_zenoh as rmw
from supervisor.wire.errors import WireError

VELOCITY_FRAME_BODY_FRD = 3


class OdometryToPose:
    def __init__(
        self,
        publish: Callable[[str], None],
        world_yaw_rad: float = 0.0,
        *,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self._publish = publish
        self.world_yaw_rad = world_yaw_rad
        self._monotonic_ns = monotonic_ns
        self._wall_ns = wall_ns
        self.clock = BootClock()
        self.received = 0
        self.published = 0
        self.refused: Counter[str] = Counter()

    def pose(
        self, payload: bytes, attachment: bytes | None, arrival_wall_ns: int, arrival_mono_ns: int
    ) -> dict[str, Any]:
        """The fleet pose of one VehicleOdometry sample; WireError if it is refused."""
        odo = px4.decode_vehicle_odometry(payload)
        if odo.velocity_frame == VELOCITY_FRAME_BODY_FRD:
            velocity_ned = rotate(odo.q_wxyz, odo.velocity_mps)
        elif odo.velocity_frame in (px4.FRAME_NED, px4.FRAME_FRD):
            velocity_ned = odo.velocity_mps
        else:
            raise WireError("vehicle_odometry.velocity_frame", f"{odo.velocity_frame} unknown")
        px4_us = odo.timestamp_us
        if attachment is not None:
            # PX4's attachment is informative only; without a good one the message's stamp does
            with contextlib.suppress(WireError):
                px4_us = rmw.decode_attachment(attachment).source_time
        self.clock.observe(px4_us, arrival_wall_ns, arrival_mono_ns)
        stamp_ns = self.clock.to_epoch_ns(odo.timestamp_us)
        yaw = self.world_yaw_rad
        return {
            "stamp_ns": arrival_wall_ns if stamp_ns is None else min(stamp_ns, arrival_wall_ns),
            "position_m": list(ned_to_world(odo.position_m, yaw)),
            "orientation_wxyz": list(attitude_to_world(odo.q_wxyz, yaw)),
            "velocity_mps": list(ned_to_world(velocity_ned, yaw)),
        }

    def on_sample(self, sample: Any) -> None:
        """The zenoh callback: decode, convert, publish (or count the refusal)."""
        arrival_wall, arrival_mono = self._wall_ns(), self._monotonic_ns()
        self.received += 1
        attachment = None if sample.attachment is None else sample.attachment.to_bytes()
        try:
            pose = self.pose(sample.payload.to_bytes(), attachment, arrival_wall, arrival_mono)
        except WireError as exc:
            self.refused[exc.field] += 1
            return
        self._publish(json.dumps(pose, separators=(",", ":")))
        self.published += 1

    def status(self) -> dict[str, object]:
        return {
            "odometry_received": self.received,
            "poses_published": self.published,
            "odometry_refused": dict(self.refused),
            "px4_reboots": self.clock.reboots,
        }
