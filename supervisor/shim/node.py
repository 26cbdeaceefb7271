"""The shim's zenoh wiring: subscriptions, the fixed-rate tick and the status message.

This is the edge: it alone reads clocks (`time.monotonic_ns` for the TTL and the tick,
`time.time_ns` for the acceptance window) and hands them to the pure `Watchdog`.

Keys (for drone <id>):
- in  `fleetsafe/drone/<id>/cmd_vel_limited`: sealed limited commands (see `envelope`);
- in  `fleetsafe/drone/<id>/caps`: sealed caps;
- out `fleetsafe/shim/<id>/status`: JSON counters, every `status_period_s`, and once at exit;
- out `fleetsafe/sim/<id>/setpoint` with the simulated-drone adapter.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from supervisor.shim import envelope as env
from supervisor.shim.autopilot import Autopilot, apply
from supervisor.shim.watchdog import COMMAND, HOVER_TTL, Setpoint, Watchdog

log = logging.getLogger("fleetsafe.shim")


def status_key(drone_id: str) -> str:
    return f"fleetsafe/shim/{drone_id}/status"


@dataclass
class ZenohSettings:
    mode: str = "peer"  # peer or client
    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    multicast_scouting: bool = True
    # A zenoh JSON5 file to start from (TLS certificates, user/password, lease): how the shim
    # joins a secured router as its `drone-<id>` principal. The settings above are laid over it.
    config_file: str | None = None

    def config(self) -> zenoh.Config:
        conf = zenoh.Config.from_file(self.config_file) if self.config_file else zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(self.connect))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(self.listen))
        return conf


class ShimNode:
    """Runs one drone's watchdog on a zenoh session and drives its autopilot at `tick_hz`."""

    def __init__(
        self,
        session: zenoh.Session,
        watchdog: Watchdog,
        autopilot: Autopilot,
        *,
        tick_hz: float = 20.0,
        status_period_s: float = 0.5,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        wall_ns: Callable[[], int] = time.time_ns,
    ):
        if not 2.0 < tick_hz <= 1000.0:
            raise ValueError("tick_hz must be above PX4's 2 Hz offboard minimum and at most 1 kHz")
        self.session = session
        self.watchdog = watchdog
        self.autopilot = autopilot
        self.tick_ns = round(1e9 / tick_hz)
        self.status_period_ns = round(status_period_s * 1e9)
        self._monotonic_ns = monotonic_ns
        self._wall_ns = wall_ns
        self._lock = threading.Lock()
        self.stop = threading.Event()
        self.ticks = 0
        self.hover_ticks = 0
        self.last_setpoint: Setpoint | None = None
        # last command received -> first hover tick, on the shim's own clock (bound: TTL + tick)
        self.ttl_hover_after_ns: int | None = None
        drone_id = watchdog.drone_id
        self._status_pub = session.declare_publisher(status_key(drone_id))
        self._subs = [
            session.declare_subscriber(
                env.key_expression(drone_id, env.KIND_LIMITED), self._on_command
            ),
            session.declare_subscriber(env.key_expression(drone_id, env.KIND_CAPS), self._on_caps),
        ]

    def _on_command(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        with self._lock:
            result = self.watchdog.on_command(payload, self._monotonic_ns(), self._wall_ns())
        if isinstance(result, env.Refusal):
            log.debug("refused command: %s %s", result.reason, result.detail)

    def _on_caps(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        with self._lock:
            result = self.watchdog.on_caps(payload, self._monotonic_ns(), self._wall_ns())
        if isinstance(result, env.Refusal):
            log.debug("refused caps: %s %s", result.reason, result.detail)

    def step(self, now_ns: int) -> Setpoint:
        """One tick: arbitrate, send to the autopilot, log hover transitions."""
        with self._lock:
            setpoint = self.watchdog.tick(now_ns)
        apply(self.autopilot, setpoint, now_ns)
        previous = self.last_setpoint
        if previous is not None and previous.hover != setpoint.hover:
            if setpoint.hover:
                last = self.watchdog.last_received_ns()
                if setpoint.reason == HOVER_TTL and last is not None:
                    self.ttl_hover_after_ns = now_ns - last
                log.warning("hover: %s", setpoint.reason)
            else:
                log.warning("commands resumed from %s", setpoint.supervisor_id)
        self.last_setpoint = setpoint
        self.ticks += 1
        self.hover_ticks += setpoint.hover
        return setpoint

    def status(self) -> dict[str, object]:
        with self._lock:
            status = self.watchdog.status()
        sp = self.last_setpoint
        status.update(
            stamp_ns=self._wall_ns(),
            ticks=self.ticks,
            hover_ticks=self.hover_ticks,
            mode=("hover" if sp is None or sp.hover else COMMAND),
            reason=(sp.reason if sp is not None else ""),
            clamped=(sp.clamped if sp is not None else False),
            ttl_hover_after_ms=(
                None if self.ttl_hover_after_ns is None else self.ttl_hover_after_ns / 1e6
            ),
        )
        autopilot_status = getattr(self.autopilot, "status", None)  # px4-zenoh's stream state
        if autopilot_status is not None:
            status["autopilot"] = autopilot_status()
        return status

    def publish_status(self) -> dict[str, object]:
        status = self.status()
        self._status_pub.put(json.dumps(status, separators=(",", ":")))
        return status

    def run(self, duration_s: float | None = None) -> dict[str, object]:
        """Tick until `stop` is set (or for `duration_s`); hover once more, return the status."""
        start = self._monotonic_ns()
        deadline = None if duration_s is None else start + round(duration_s * 1e9)
        next_tick = start
        next_status = start
        try:
            while not self.stop.is_set():
                now = self._monotonic_ns()
                if deadline is not None and now >= deadline:
                    break
                self.step(now)
                if now >= next_status:
                    self.publish_status()
                    next_status = now + self.status_period_ns
                next_tick += self.tick_ns
                if next_tick < now:  # overran by more than a period: resynchronise, don't burst
                    next_tick = now + self.tick_ns
                self.stop.wait(max(0.0, (next_tick - self._monotonic_ns()) / 1e9))
        finally:
            self.autopilot.hover(self._monotonic_ns())
        return self.publish_status()

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._status_pub.undeclare()
        self.autopilot.close()
