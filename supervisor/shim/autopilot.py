"""The autopilot interface the shim drives, and the simulated drone's adapter.

Velocities are in the fleetsafe world frame (x, y horizontal, z up; m/s) and yaw rates are about
world z-up (rad/s, counter-clockwise seen from above). Each adapter converts to its autopilot's
frame. The shim calls exactly one of `send_velocity` or `hover` on every tick, so adapters that
need a continuous stream (PX4 offboard) get one at the tick rate.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Protocol

from supervisor.shim.watchdog import Setpoint


class Autopilot(Protocol):
    def send_velocity(
        self, velocity_mps: tuple[float, float, float], yaw_rate_rps: float, now_ns: int
    ) -> None:
        """Command a velocity setpoint (world frame) at monotonic time `now_ns`."""

    def hover(self, now_ns: int) -> None:
        """Command a hover: zero velocity and zero yaw rate."""

    def close(self) -> None:
        """Release the link (idempotent)."""


def apply(autopilot: Autopilot, setpoint: Setpoint, now_ns: int) -> None:
    """Send one tick's setpoint to `autopilot`."""
    if setpoint.hover:
        autopilot.hover(now_ns)
    else:
        autopilot.send_velocity(setpoint.velocity_mps, setpoint.yaw_rate_rps, now_ns)


def sim_setpoint_key(drone_id: str) -> str:
    """Where the simulated-drone adapter publishes the applied setpoint."""
    return f"fleetsafe/sim/{drone_id}/setpoint"


class SimAdapter:
    """The demo's simulated drone: each applied setpoint as JSON handed to `publish`.

    Payload: `{"drone_id", "stamp_ns", "velocity_mps": [x, y, z], "yaw_rate_rps", "hover"}`, with
    `stamp_ns` from the injected wall clock. The node publishes it on `sim_setpoint_key(id)`.
    """

    def __init__(
        self, drone_id: str, publish: Callable[[bytes], None], wall_clock: Callable[[], int]
    ):
        self.drone_id = drone_id
        self._publish = publish
        self._wall_clock = wall_clock
        self.sent = 0

    def _emit(
        self, velocity_mps: tuple[float, float, float], yaw_rate_rps: float, hover: bool
    ) -> None:
        message = {
            "drone_id": self.drone_id,
            "stamp_ns": self._wall_clock(),
            "velocity_mps": list(velocity_mps),
            "yaw_rate_rps": yaw_rate_rps,
            "hover": hover,
        }
        self._publish(json.dumps(message, separators=(",", ":")).encode("utf-8"))
        self.sent += 1

    def send_velocity(
        self, velocity_mps: tuple[float, float, float], yaw_rate_rps: float, now_ns: int
    ) -> None:
        self._emit(velocity_mps, yaw_rate_rps, False)

    def hover(self, now_ns: int) -> None:
        self._emit((0.0, 0.0, 0.0), 0.0, True)

    def close(self) -> None:
        pass
