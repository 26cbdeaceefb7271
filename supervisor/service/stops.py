"""The supervisor's operator stops: its own guard on the stop keys, read by the decision loop.

Stop, release and heartbeat messages are handled on zenoh's receive thread (verified and
latched under a lock: a few microseconds, never blocking) and wake the loop for a whole-fleet
tick, so every drone in scope gets its hold or landing at once. The loop reads the active stops
(`active`), lays them over each batch (`core.stopped.apply_stops`), and hands every event to
the sink in order with the inputs (the compliance log's `StopEvent`s). The supervisor answers
`fleetsafe/stops/latched/supervisor-<id>` with the signed stops it holds, and asks the same of
every holder when it starts (and again every 0.5 s for its first 10 s: its routes to the shims
may not be known yet), so a restarted supervisor re-latches what the shims still hold.

Until a sealed drone's shim (`key_file` set: the supervisor signs its commands for a shim) has
answered that query, the supervisor does not know whether the shim holds a stop for it, so it
holds the drone itself (`binding = stop`, the stop `readback-shim-<id>`, by this supervisor):
a restarted supervisor never publishes an unstopped command to a drone whose shim still holds
a stop. The hold ends at the shim's answer, or after READBACK_S with none (a shim that cannot
be reached applies none of the supervisor's commands anyway), with a warning naming the shim.
These holds are the supervisor's own: not latched, not stop events, never released.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable

from supervisor.core.capmodel import CapModel
from supervisor.service.config import FleetConfig
from supervisor.service.transport import Transport
from supervisor.shim.keys import load_key
from supervisor.stops import envelope as env
from supervisor.stops.guard import Event, InterlockConfig, StopGuard
from supervisor.stops.latch import DRONE, FLEET, HOLD, ZONE, Scope, Stop

log = logging.getLogger("fleetsafe.stops")
# A query sent before the session knows its routes to the shims gets no reply (a restarted
# supervisor's first one, under load, did: it then published commands under a stop the shims
# still held). The latched stops are asked for again every READBACK_PERIOD_S for the first
# READBACK_S after start; a stop already latched, or released, is not latched again.
READBACK_S = 10.0
READBACK_PERIOD_S = 0.5


def principals(config: FleetConfig) -> dict[str, env.Principal]:
    """The operators' keys, refused when one is also a drone's key (kept apart)."""
    drone_keys = {load_key(d.key_file) for d in config.drones if d.key_file is not None}
    out: dict[str, env.Principal] = {}
    for op in config.stops.operators:
        key = load_key(op.key_file)
        if key in drone_keys:
            raise ValueError(f"stops.operators {op.id}: {op.key_file} holds a drone key")
        prev = out.get(op.id)
        keys = (prev.keys if prev else ()) + (key,)
        out[op.id] = env.Principal(op.id, keys, op.release and (prev is None or prev.may_release))
    return out


def zone_scope(model: CapModel, zone_id: str) -> Scope:
    """A zone of the policy as a stop scope (its polygon and height band)."""
    if zone_id not in model.zone_ids:
        raise ValueError(f"zone {zone_id!r}: not a zone of the policy ({list(model.zone_ids)})")
    z = model.zone_ids.index(zone_id)
    poly = tuple((float(x), float(y)) for x, y in model.zone_polygons[z])
    lo, hi = (float(v) for v in model.zone_z_m[z])
    return Scope(ZONE, zone_id, poly, (lo, hi))


def interlocks(config: FleetConfig, model: CapModel) -> list[InterlockConfig]:
    out = []
    for il in config.stops.interlocks:
        if il.scope == FLEET:
            scope = Scope(FLEET)
        elif il.scope == DRONE:
            scope = Scope(DRONE, il.target or "")
        else:
            scope = zone_scope(model, il.target or "")
        out.append(InterlockConfig(il.id, scope, il.action, round(il.timeout_s * 1e9)))
    return out


class ServiceStops:
    def __init__(
        self,
        config: FleetConfig,
        model: CapModel,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.enabled = bool(config.stops.operators)
        self.holder = f"supervisor-{config.supervisor_id}"
        self.land_speed_mps = config.stops.land_speed_mps
        verifier = env.Verifier(
            principals(config), max_age_ns=round(config.stops.release_max_age_s * 1e9)
        )
        self._monotonic_ns, self._wall_ns = monotonic_ns, wall_ns
        self.guard = StopGuard(verifier, interlocks(config, model), now_ns=monotonic_ns())
        self._lock = threading.Lock()
        self._wake: Callable[[], None] = lambda: None
        self._transport: Transport | None = None
        self._readback_until_ns = 0
        self._next_readback_ns = 0
        # sealed drones whose shim has not answered the read-back yet: holder -> its hold
        self._unread: dict[str, Stop] = {}
        if self.enabled:
            stamp_ns = wall_ns()
            for d in config.drones:
                if d.key_file is not None:
                    shim = f"shim-{d.id}"
                    self._unread[shim] = Stop(
                        stop_id=f"readback-{shim}",
                        scope=Scope(DRONE, d.id),
                        action=HOLD,
                        reason=f"{shim}'s latched stops not read back yet",
                        operator_id=self.holder,
                        stamp_ns=stamp_ns,
                    )

    def connect(self, transport: Transport, wake: Callable[[], None]) -> None:
        """Subscribe to the stop keys, answer the latched query, read back other holders'."""
        if not self.enabled:
            return
        self._wake = wake
        transport.subscribe(env.STOP_KEY, self._on_stop)
        transport.subscribe(env.RELEASE_KEY, self._on_release)
        transport.subscribe(env.ALL_HEARTBEATS, self._on_heartbeat)
        transport.queryable(env.latched_key(self.holder), self.latched)
        transport.query(env.ALL_LATCHED, self._on_latched)
        now = self._monotonic_ns()
        self._transport = transport
        self._readback_until_ns = now + round(READBACK_S * 1e9)
        self._next_readback_ns = now + round(READBACK_PERIOD_S * 1e9)

    def _on_stop(self, key: str, payload: bytes) -> None:
        with self._lock:
            result = self.guard.on_stop(payload, self._wall_ns())
        if isinstance(result, env.Refused):
            log.warning("refused stop from %s: %s %s", result.operator_id, result.reason,
                        result.detail)  # fmt: skip
        else:
            log.warning("stop %s", result.label)
            self._wake()

    def _on_release(self, key: str, payload: bytes) -> None:
        with self._lock:
            result = self.guard.on_release(payload, self._monotonic_ns(), self._wall_ns())
        if isinstance(result, env.Refused):
            log.warning("refused release from %s: %s %s", result.operator_id, result.reason,
                        result.detail)  # fmt: skip
        else:
            log.warning("released %s", ", ".join(s.stop_id for s in result) or "nothing")
            self._wake()

    def _on_heartbeat(self, key: str, payload: bytes) -> None:
        with self._lock:
            n = len(self.guard.latch)
            self.guard.on_heartbeat(payload, key, self._monotonic_ns(), self._wall_ns())
            latched = len(self.guard.latch) > n
        if latched:
            self._wake()

    def _on_latched(self, key: str, payload: bytes) -> None:
        try:
            stops = json.loads(payload)
            if not isinstance(stops, list):
                raise ValueError("not a list")
        except ValueError as exc:  # the shim's state is still unknown: its hold stays
            log.warning("latched stops from %s: %s", key, exc)
            return
        with self._lock:
            adopted = [
                self.guard.on_stop(s.encode(), self._wall_ns()) for s in stops if isinstance(s, str)
            ]
            # its stops latched first, under the same lock: no iteration sees neither (a stop
            # refused here is counted in status and recorded as a refusal event by the guard)
            read = self._unread.pop(key.rsplit("/", 1)[-1], None)
        if read is not None or any(isinstance(s, Stop) for s in adopted):
            self._wake()

    def latched(self) -> bytes:
        with self._lock:
            active = self.guard.latch.active()
        return json.dumps([s.payload.decode() for s in active if s.payload]).encode()

    def active(self) -> list[Stop]:
        """Poll the interlocks, then the active stops (the decision loop, each iteration)."""
        if not self.enabled:
            return []
        now = self._monotonic_ns()
        if self._transport is not None and self._next_readback_ns <= now < self._readback_until_ns:
            self._next_readback_ns = now + round(READBACK_PERIOD_S * 1e9)
            self._transport.query(env.ALL_LATCHED, self._on_latched)  # replies on zenoh's thread
        with self._lock:
            self.guard.poll(now, self._wall_ns())
            active = self.guard.latch.active()
            if not self._unread:
                return active
            if now < self._readback_until_ns or self._transport is None:
                return active + list(self._unread.values())
            silent, self._unread = sorted(self._unread), {}
        log.warning("no latched stops read back from %s within %.0f s: serving on the stops "
                    "this supervisor holds", ", ".join(silent), READBACK_S)  # fmt: skip
        return active

    def unread(self) -> list[str]:
        """The shims whose latched stops are not read back yet (their drones held)."""
        with self._lock:
            return sorted(self._unread)

    def drain_events(self) -> list[Event]:
        if not self.enabled:
            return []
        with self._lock:
            return self.guard.drain_events()

    def status(self) -> dict[str, object]:
        """The guard's status, and the shims whose latched stops are not read back yet (their
        drones held) with the seconds left before the supervisor serves without them (None
        when none is unread, or before it connects)."""
        with self._lock:
            unread, guard = sorted(self._unread), self.guard.status()
        left_s = None
        if unread and self._transport is not None:
            left_s = max(0.0, (self._readback_until_ns - self._monotonic_ns()) * 1e-9)
        return {**guard, "unread_shims": unread, "readback_left_s": left_s}
