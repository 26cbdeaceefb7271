"""The shim's zenoh wiring: subscriptions, the fixed-rate tick and the status message.

This is the edge: it alone reads clocks (`time.monotonic_ns` for the TTL and the tick,
`time.time_ns` for the acceptance window) and hands them to the pure `Watchdog`.

Keys (for drone <id>):
- in  `fleetsafe/drone/<id>/cmd_vel_limited`: sealed limited commands (see `envelope`);
- in  `fleetsafe/drone/<id>/caps`: sealed caps;
- out `fleetsafe/shim/<id>/status`: JSON counters, every `status_period_s`, and once at exit;
- out `fleetsafe/sim/<id>/setpoint` with the simulated-drone adapter.
With operator keys configured (`stop_obey`), also:
- in  `fleetsafe/stops/stop`, `fleetsafe/stops/release`, `fleetsafe/stops/heartbeat/*`;
- in  `fleetsafe/drone/<id>/pose` (where the drone is, for zone stops and landing);
- queryable `fleetsafe/stops/latched/shim-<id>`: the signed stops it holds; at start it asks
  `fleetsafe/stops/latched/*` for the stops other holders latched while it was away.
A stop wakes the tick loop at once, so it reaches the autopilot on the next tick at the latest.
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
from supervisor.shim.stop_obey import ShimStops
from supervisor.shim.watchdog import COMMAND, HOVER_TTL, Setpoint, Watchdog
from supervisor.stops import envelope as stop_env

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
        stops: ShimStops | None = None,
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
        self._wake = threading.Event()  # a stop arrived: tick now
        self.stops = stops
        # stop id -> (monotonic arrival, ticks done at arrival); then the first obeying tick
        self._stop_arrivals: dict[str, tuple[int, int]] = {}
        self.stop_obeyed: dict[str, dict[str, float]] = {}
        self.ticks = 0
        self.hover_ticks = 0
        self.last_setpoint: Setpoint | None = None
        # last command received -> first hover tick, on the shim's own clock (bound: TTL + tick)
        self.ttl_hover_after_ns: int | None = None
        # that command's receive time, on the same clock (lets a test on the same host tell
        # the shim's part of a link-loss reaction from the transport's on either side of it)
        self.ttl_hover_from_ns: int | None = None
        drone_id = watchdog.drone_id
        self._status_pub = session.declare_publisher(status_key(drone_id))
        self._subs = [
            session.declare_subscriber(
                env.key_expression(drone_id, env.KIND_LIMITED), self._on_command
            ),
            session.declare_subscriber(env.key_expression(drone_id, env.KIND_CAPS), self._on_caps),
        ]
        self._queryables: list[zenoh.Queryable[None]] = []
        if stops is not None:
            self._subs += [
                session.declare_subscriber(stop_env.STOP_KEY, self._on_stop),
                session.declare_subscriber(stop_env.RELEASE_KEY, self._on_release),
                session.declare_subscriber(stop_env.ALL_HEARTBEATS, self._on_heartbeat),
                session.declare_subscriber(f"fleetsafe/drone/{drone_id}/pose", self._on_pose),
            ]
            latched = self._latched_key = stop_env.latched_key(f"shim-{drone_id}")
            self._queryables.append(session.declare_queryable(latched, self._on_latched_query))
            session.get(stop_env.ALL_LATCHED, self._on_latched_reply, timeout=2.0)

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

    # ------------------------------------------------------------------ operator stops
    def _on_stop(self, sample: zenoh.Sample) -> None:
        assert self.stops is not None
        payload = sample.payload.to_bytes()
        now = self._monotonic_ns()
        with self._lock:
            result = self.stops.guard.on_stop(payload, self._wall_ns())
            if isinstance(result, stop_env.Refused):
                log.warning("refused stop: %s %s", result.reason, result.detail)
                return
            self._stop_arrivals.setdefault(result.stop_id, (now, self.ticks))
        self._wake.set()

    def _on_release(self, sample: zenoh.Sample) -> None:
        assert self.stops is not None
        payload = sample.payload.to_bytes()
        with self._lock:
            result = self.stops.guard.on_release(payload, self._monotonic_ns(), self._wall_ns())
        if isinstance(result, stop_env.Refused):
            log.warning("refused release: %s %s", result.reason, result.detail)
        else:
            log.warning("released: %s", ", ".join(s.stop_id for s in result) or "nothing")

    def _on_heartbeat(self, sample: zenoh.Sample) -> None:
        assert self.stops is not None
        payload, key = sample.payload.to_bytes(), str(sample.key_expr)
        with self._lock:
            before = len(self.stops.guard.latch)
            result = self.stops.guard.on_heartbeat(
                payload, key, self._monotonic_ns(), self._wall_ns()
            )
            latched = len(self.stops.guard.latch) > before
        if isinstance(result, stop_env.Refused):
            log.debug("refused heartbeat: %s %s", result.reason, result.detail)
        if latched:
            self._wake.set()

    def _on_pose(self, sample: zenoh.Sample) -> None:
        assert self.stops is not None
        payload = sample.payload.to_bytes()
        with self._lock:
            self.stops.on_pose(payload, self._monotonic_ns())

    def _on_latched_query(self, query: zenoh.Query) -> None:
        assert self.stops is not None
        with self._lock:
            payloads = [s.payload.decode() for s in self.stops.guard.latch.active() if s.payload]
        query.reply(self._latched_key, json.dumps(payloads))

    def _on_latched_reply(self, reply: zenoh.Reply) -> None:
        assert self.stops is not None
        if reply.ok is None:
            return
        try:
            payloads = json.loads(reply.ok.payload.to_bytes())
            if not isinstance(payloads, list):
                raise ValueError("not a list")
        except ValueError as exc:
            log.warning("latched stops from %s: %s", reply.ok.key_expr, exc)
            return
        now = self._monotonic_ns()
        with self._lock:
            for p in payloads:
                if not isinstance(p, str):
                    continue
                result = self.stops.guard.on_stop(p.encode(), self._wall_ns())
                if not isinstance(result, stop_env.Refused):
                    self._stop_arrivals.setdefault(result.stop_id, (now, self.ticks))
        self._wake.set()

    def _obeyed(self, setpoint: Setpoint, now_ns: int) -> None:
        """Record the first tick that obeyed each newly arrived stop (arrival -> autopilot)."""
        sid = setpoint.stop_id
        if sid is None or sid in self.stop_obeyed or sid not in self._stop_arrivals:
            return
        rx_ns, rx_ticks = self._stop_arrivals.pop(sid)
        self.stop_obeyed[sid] = {
            "after_ms": (now_ns - rx_ns) / 1e6,
            "ticks": self.ticks - rx_ticks + 1,  # 1: the first tick after its arrival
        }
        log.warning("stop %s: %s", sid, setpoint.reason)

    def step(self, now_ns: int) -> Setpoint:
        """One tick: arbitrate, obey any stop, send to the autopilot, log hover transitions."""
        with self._lock:
            setpoint = self.watchdog.tick(now_ns)
            if self.stops is not None:
                setpoint = self.stops.override(setpoint, now_ns, self._wall_ns())
                self._obeyed(setpoint, now_ns)
            # counted here, under the lock a stop's arrival is recorded with: a stop arriving
            # while this tick sends its setpoint belongs to the next tick, which obeys it
            # (counted after the send, the next tick's obedience was reported as 2 ticks)
            self.ticks += 1
        apply(self.autopilot, setpoint, now_ns)
        previous = self.last_setpoint
        if previous is not None and previous.hover != setpoint.hover:
            if setpoint.hover:
                last = self.watchdog.last_received_ns()
                if setpoint.reason == HOVER_TTL and last is not None:
                    self.ttl_hover_after_ns = now_ns - last
                    self.ttl_hover_from_ns = last
                log.warning("hover: %s", setpoint.reason)
            else:
                log.warning("commands resumed from %s", setpoint.supervisor_id)
        self.last_setpoint = setpoint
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
            ttl_hover_from_ns=self.ttl_hover_from_ns,
        )
        if sp is not None and sp.stop_id is not None:
            status["mode"] = sp.reason
        if self.stops is not None:
            with self._lock:
                status["stops"] = self.stops.guard.status()
                status["stop_obeyed"] = dict(self.stop_obeyed)
                status["interlock_stops"] = dict(self.stops.interlock_stops)
                status["stop_id"] = sp.stop_id if sp is not None else None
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
                if self._wake.wait(max(0.0, (next_tick - self._monotonic_ns()) / 1e9)):
                    self._wake.clear()  # a stop arrived: this tick now, the period unchanged
        finally:
            self.autopilot.hover(self._monotonic_ns())
        return self.publish_status()

    def request_stop(self) -> None:
        """End `run` (from a signal handler or another thread)."""
        self.stop.set()
        self._wake.set()

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()
        for sub in self._subs:
            sub.undeclare()
        self._status_pub.undeclare()
        self.autopilot.close()
