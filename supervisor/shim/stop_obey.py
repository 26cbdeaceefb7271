"""The shim's own obedience to operator stops: no supervisor needed.

The shim runs a `StopGuard` on the stop, release and heartbeat messages it subscribes to, and
knows where its drone is from the drone's own pose messages (`fleetsafe/drone/<id>/pose`,
JSON: `position_m`). On every tick, after the watchdog has chosen a command, `override` replaces
it when a stop covers the drone: `hold` is a hover, `land` a descent at the land speed until
the floor. Whatever the supervisors say, a stopped drone stays stopped until a release for the
stop's scope verifies here. A pose older than `pose_timeout_ns` counts as unknown: the drone is
then inside every stopped zone.

Pure: the clocks are parameters (`now_ns` monotonic, `wall_ns` Unix ns).
"""

from __future__ import annotations

import json
import math

from supervisor.shim.watchdog import Setpoint
from supervisor.stops.guard import StopGuard
from supervisor.stops.latch import HOLD, LAND_SPEED_MPS, land_velocity_mps

STOP_HOLD = "stop"
STOP_LAND = "stop_land"
POSE_TIMEOUT_NS = 500_000_000


class ShimStops:
    def __init__(
        self,
        drone_id: str,
        guard: StopGuard,
        *,
        land_speed_mps: float = LAND_SPEED_MPS,
        pose_timeout_ns: int = POSE_TIMEOUT_NS,
    ) -> None:
        self.drone_id = drone_id
        self.guard = guard
        self.land_speed_mps = land_speed_mps
        self.pose_timeout_ns = pose_timeout_ns
        self.position_m: tuple[float, float, float] | None = None
        self.pose_rx_ns: int | None = None
        self.bad_poses = 0
        self._prev_tick_ns: int | None = None
        # interlock id@stamp -> silence (ms) when its stop latched, and at the tick before
        self.interlock_stops: dict[str, dict[str, float | None]] = {}

    def on_pose(self, payload: bytes, now_ns: int) -> bool:
        """Remember the drone's position from its pose message; False if unusable."""
        try:
            obj = json.loads(payload)
            p = obj["position_m"]
            if obj.get("drone_id", self.drone_id) != self.drone_id or len(p) != 3:
                raise ValueError("position_m")
            pos = (float(p[0]), float(p[1]), float(p[2]))
            if not all(map(math.isfinite, pos)):
                raise ValueError("position_m")
        except (ValueError, TypeError, KeyError, IndexError, RecursionError):
            self.bad_poses += 1
            return False
        self.position_m, self.pose_rx_ns = pos, now_ns
        return True

    def position(self, now_ns: int) -> tuple[float, float, float] | None:
        if self.pose_rx_ns is None or now_ns - self.pose_rx_ns > self.pose_timeout_ns:
            return None
        return self.position_m

    def override(self, setpoint: Setpoint, now_ns: int, wall_ns: int) -> Setpoint:
        """The setpoint to send: `setpoint`, or the stop's hold or landing."""
        for stop in self.guard.poll(now_ns, wall_ns):
            w = self.guard.watches.get(stop.operator_id)
            if w is not None:
                prev = self._prev_tick_ns
                self.interlock_stops[stop.stop_id] = {
                    "silent_ms": (now_ns - w.last_rx_ns) / 1e6,
                    "silent_prev_tick_ms": None if prev is None else (prev - w.last_rx_ns) / 1e6,
                    "timeout_ms": w.config.timeout_ns / 1e6,
                }
        self._prev_tick_ns = now_ns
        if not len(self.guard.latch):
            return setpoint
        pos = self.position(now_ns)
        binding = self.guard.latch.binding(self.drone_id, pos)
        if binding is None:
            return setpoint
        sid = binding.winner.stop_id
        if binding.action == HOLD:
            return Setpoint((0.0, 0.0, 0.0), 0.0, True, STOP_HOLD, limit_mps=0.0, stop_id=sid)
        velocity = land_velocity_mps(None if pos is None else pos[2], self.land_speed_mps)
        return Setpoint(velocity, 0.0, False, STOP_LAND, limit_mps=self.land_speed_mps, stop_id=sid)
