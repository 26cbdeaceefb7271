"""The supervisor: inputs in, one vectorized decision per loop iteration, outputs out.

One thread runs the loop. It drains the transport's input rings itself (`Transport.poll`, into
the inbox), so taking inputs and publishing outputs never hand the interpreter between threads.
Each iteration drains the inbox (the newest input per key that arrived since the last
iteration), applies it to the state, and, if any command arrived or the
watchdog tick is due, calls `decide` once with the freshest state: for the drones whose command
arrived (between ticks), or for the whole fleet (on a tick). It then publishes a limited command
for every drone whose command arrived, plus the watchdog's hovers and caps keepalives. Under
load one `decide` serves many commands, which is what lets one Python process keep up with a
large fleet; under overload, older inputs are superseded rather than queued.

Direct lane (`direct_commands`, on by default), for commands delivered on another thread than
the loop's (direct callbacks: ROS 2 drones' per-namespace keys, or a transport that delivers
on the publisher's thread; zenoh's rings are drained by the loop itself, so their commands are
batched): when such a command arrives while the loop is idle (nothing pending, the state lock
free), the delivering callback runs that iteration itself instead of waking the loop (the
thread hop was a third of a lightly loaded supervisor's latency). It never waits: the lock is
only tried, and the lane closes whenever its work would take more than a quarter of the
receive thread's time (`DIRECT_DUTY`), so under load every command goes through the inbox and
is batched as above. One lock serialises iterations, so the
state, the outputs and the sink see one iteration at a time whichever thread runs it.
"""

from __future__ import annotations

import logging
import threading
import time

from supervisor.core.clock import Clock, SystemClock
from supervisor.core.engine import decide
from supervisor.core.stopped import apply_stops
from supervisor.service import setup
from supervisor.service.config import FleetConfig
from supervisor.service.gc_pauses import GcPauses
from supervisor.service.inbox import Inbox, Inputs, RingCallback
from supervisor.service.ingest import Ingest
from supervisor.service.outputs import Outputs
from supervisor.service.rejections import Rejections
from supervisor.service.rmw_graph import RmwGraph
from supervisor.service.sink import DecisionSink, NullSink
from supervisor.service.status import LoopStats, status_json
from supervisor.service.stops import ServiceStops
from supervisor.service.transport import Transport
from supervisor.stops.latch import Stop
from supervisor.stops.record import STOP_TOPIC, StopRecord
from supervisor.wire import keys

log = logging.getLogger("fleetsafe.service")
# The direct lane's share of the receive thread: after a direct iteration of d ns, the next
# command goes direct only (1 / DIRECT_DUTY - 1) * d ns later.
DIRECT_DUTY = 0.25
# Input rings hold two samples per drone (source) and this many more, and at least RING_MIN.
# The loop drains them all before each iteration, so a ring's size adds no latency: it is what
# arrives while the loop is busy or held off, RING_MIN samples before any is lost (~0.3 s at
# 1,000 drones' 50,000 commands/s, several seconds at a few drones, or a flood of ~10,000
# payloads/s from a rogue client held for 1.5 s). Beyond it the oldest are dropped with no
# Python work, uncounted (zenoh does not count them); the inbox counts what it supersedes.
RING_SLACK = 256
RING_MIN = 16384
# With nothing waiting, the loop looks at the rings again after this long: the added latency
# of an input that arrives meanwhile, at ~2,000 idle looks a second. Each costs the loop's
# thread ~16-17 µs of CPU on the 2-core test box, nearly all of it the kernel's sleep and
# wake-up (`Doorbell`), so an idle supervisor spends ~3 % of a core looking.
POLL_IDLE_S = 0.0005


def ring_size(keys: int) -> int:
    """The input ring for a stream over `keys` keys (see above)."""
    return max(RING_MIN, 2 * keys + RING_SLACK)


class Supervisor:
    def __init__(
        self,
        config: FleetConfig,
        transport: Transport,
        clock: Clock | None = None,
        sink: DecisionSink | None = None,
        loaded: setup.Loaded | None = None,
    ) -> None:
        self.config = config
        self.transport = transport
        self.clock = clock or SystemClock()
        self.sink = sink or NullSink()
        self.loaded = loaded or setup.load_model(config)
        self.fleet = setup.new_fleet(config, self.loaded)
        self.detections = setup.new_detections(config)
        self.rejections = Rejections(round(config.reject_log_interval_s * 1e9))
        self.ingest = Ingest(config, self.fleet, self.detections, self.rejections, self.sink)
        # bounded by the keys that can matter: every drone's pose and command, every source
        self.inbox = Inbox(self.clock, max_keys=4 * len(config.drones) + 4096)
        has_rmw = any(d.codec == "rmw_zenoh" for d in config.drones)
        self.rmw = RmwGraph(config, transport.session_id()) if has_rmw else None
        self.outputs = Outputs(config, transport, self.rmw)
        self.stops = ServiceStops(config, self.loaded.model, wall_ns=self.clock.now_ns)
        self._stop_tick = False  # a stop or release arrived: decide the whole fleet now
        self.stats = LoopStats()
        self.gc_pauses = GcPauses()  # timed while the loop runs (start to stop)
        self.period_s = 1.0 / config.watchdog_hz
        self.started_ns = self.clock.now_ns()
        self._stop = threading.Event()
        self._lock = threading.Lock()  # one iteration at a time, loop or direct lane
        self._direct = False  # opened by start(): tests driving step() by hand keep it shut
        self._direct_after_ns = 0
        self._thread: threading.Thread | None = None
        self._loop_ident: int | None = None  # the loop thread's, once it runs
        self.loop_native_id: int | None = None  # its id for the OS (status reads its schedstat)
        self._next_tick = time.monotonic()

    # ------------------------------------------------------------------ wiring
    def connect(self) -> None:
        """Subscribe, declare the status queryable and the liveliness tokens (fleetsafe's, and
        rmw_zenoh's of its ROS node and endpoints)."""
        push = self.inbox.push
        t = self.transport
        t.expect(self._input_keys())  # cached routes for every input key (zenoh_transport)
        # high-rate streams: rings that keep the newest samples (poses first: see _Pump)
        ring = ring_size(len(self.config.drones))
        # A ring's whole pass goes to `push_many` where the transport delivers passes: on the
        # loop's thread, where `on_command` only queues (what `push_many` does).
        many = self.inbox.push_many
        poses = RingCallback(lambda k, p: push("pose", k, p), lambda ps: many("pose", ps))
        t.subscribe(keys.ALL_POSES, poses, ring)
        t.subscribe(keys.ALL_COMMANDS, RingCallback(self.on_command, self._ring_commands), ring)
        sources_ring = ring_size(2 * len(self.config.sources))
        frames = RingCallback(
            lambda k, p: push("detections", k, p), lambda ps: many("detections", ps)
        )
        t.subscribe(keys.ALL_DETECTIONS, frames, sources_ring)
        for d in self.config.drones:
            if d.codec == "ros2" and d.ros_namespace:
                t.subscribe(keys.ros_odom(d.ros_namespace), lambda k, p: push("pose", k, p))
                t.subscribe(keys.ros_cmd_vel(d.ros_namespace), self.on_command)
        for e in self.rmw.endpoints if self.rmw else ():
            if e.role == "pose":
                t.subscribe_attached(e.key, lambda k, p, a: push("pose", k, p, attachment=a))
            elif e.role == "cmd_vel":
                t.subscribe_attached(e.key, self.on_command)
        self.stops.connect(t, self._on_stop_change)
        sid = self.config.supervisor_id
        t.queryable(keys.status(sid), self.status)
        t.liveliness_token(keys.alive(sid))
        for token in self.rmw.tokens() if self.rmw else ():  # what `ros2 topic list` reads
            t.liveliness_token(token)

    def _input_keys(self) -> list[str]:
        out = []
        for d in self.config.drones:
            if d.codec == "ros2" and d.ros_namespace:
                out += [keys.ros_odom(d.ros_namespace), keys.ros_cmd_vel(d.ros_namespace)]
            elif d.codec == "rmw_zenoh" and d.ros_namespace:
                ns, dom, distro = d.ros_namespace, d.domain_id, d.distro
                out += [keys.rmw_odom(dom, ns, distro), keys.rmw_cmd_vel(dom, ns, distro)]
            else:
                out += [keys.pose(d.id), keys.cmd_vel(d.id)]
        return out + [keys.detections(s.id) for s in self.config.sources]

    def on_command(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        """A command from the transport: served at once when the loop is idle (the direct
        lane), otherwise left in the inbox for the loop. Never waits, never raises. On the
        loop's own thread (its `poll` of the rings) it only queues: the loop runs next."""
        if (
            threading.get_ident() == self._loop_ident
            or not self._direct
            or len(self.inbox)
            or time.perf_counter_ns() < self._direct_after_ns
            or not self._lock.acquire(blocking=False)
        ):
            self.inbox.push("cmd_vel", key, payload, attachment=attachment)
            return
        if not self._direct:  # stop() began between the check above and the lock: stay out
            self._lock.release()
            self.inbox.push("cmd_vel", key, payload, attachment=attachment)
            return
        t0 = time.perf_counter_ns()
        try:
            self.inbox.push("cmd_vel", key, payload, wake=False, attachment=attachment)
            self.step(False)
            self.stats.direct += 1
        except Exception:  # as in the loop: one bad iteration never stops the service
            self.stats.errors += 1
            log.exception("direct iteration failed")
        finally:
            t1 = time.perf_counter_ns()
            self._direct_after_ns = t1 + round((t1 - t0) * (1.0 / DIRECT_DUTY - 1.0))
            self._lock.release()

    def _ring_commands(self, inputs: Inputs) -> None:
        """A pass of the commands ring (the transport's `poll`, on the loop's thread): queued,
        as `on_command` queues every command there; the loop runs next."""
        self.inbox.push_many("cmd_vel", inputs)

    def _on_stop_change(self) -> None:
        """A stop latched or released (receive thread): a whole-fleet tick at once."""
        self._stop_tick = True
        self.inbox.wake()

    def start(self) -> None:
        self.connect()
        self.gc_pauses.install()
        self._direct = self.config.direct_commands
        self._next_tick = time.monotonic() + self.period_s
        self._thread = threading.Thread(target=self._run, name="fleetsafe-decide", daemon=True)
        self._thread.start()
        log.info(
            "supervisor %s serving %d drones, %d sources, watchdog %.0f Hz",
            self.config.supervisor_id,
            len(self.fleet),
            len(self.config.sources),
            self.config.watchdog_hz,
        )

    def stop(self) -> None:
        """Stop the loop and finish the sink. The transport is closed by its owner."""
        self._direct = False  # commands still arriving are left in the inbox
        self._stop.set()
        self.inbox.wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:  # a direct iteration in progress finishes before the sink does
            self.sink.close()
        self.gc_pauses.uninstall()

    # ------------------------------------------------------------------ the loop
    def _run(self) -> None:
        self._loop_ident = threading.get_ident()
        self.loop_native_id = threading.get_native_id()
        poll = self.transport.poll
        stats = self.stats
        while not self._stop.is_set():
            t0 = time.perf_counter_ns()
            polled = poll()  # the rings' inputs into the inbox, on this thread (_Rings)
            stats.busy_ns_total += time.perf_counter_ns() - t0
            if not polled and not len(self.inbox) and not self._stop_tick:
                wait_s = self._next_tick - time.monotonic()
                if wait_s > 0.0:
                    # nothing to do: sleep until an input with a direct callback wakes the
                    # loop, the next look at the rings or the tick, whichever comes first
                    self.inbox.wait(min(POLL_IDLE_S, wait_s))
                    continue
            tick = time.monotonic() >= self._next_tick or self._stop_tick
            if tick:
                self._stop_tick = False
                self._next_tick += self.period_s
                if self._next_tick < time.monotonic():  # fell behind: do not burst ticks
                    self._next_tick = time.monotonic() + self.period_s
            try:
                with self._lock:
                    self.step(tick)
            except Exception:  # never let one bad iteration kill the service
                self.stats.errors += 1
                log.exception("decision loop iteration failed")

    def step(self, tick: bool) -> list[int]:
        """One iteration (tests call it directly with a manual clock). Returns the fleet rows
        it published for. The sink gets the batch and the batch rows published."""
        t_start = time.perf_counter_ns()
        items = self.inbox.drain()
        served = self.ingest.process(items) if items else []
        if not served and not tick:
            return []
        t0 = time.perf_counter_ns()
        now = self.clock.now_ns()
        stops = self._stops(now)
        persons = self.detections.snapshot(now)
        model, timeouts = self.loaded.model, self.loaded.timeouts
        if tick:  # the whole fleet: the watchdog looks at every drone
            batch = decide(model, self.fleet, persons, now, timeouts)
            if stops:
                batch = apply_stops(batch, self.fleet.position_m, stops, self.stops.land_speed_mps)
            t1 = time.perf_counter_ns()
            self.outputs.serve(batch, served, served)
            published = served + self.outputs.watchdog(batch, served)
            fleet_rows = published  # a whole-fleet batch: batch rows are fleet rows
            self.stats.ticks += 1
        else:  # only the drones whose command arrived
            batch = decide(model, self.fleet, persons, now, timeouts, rows=served)
            if stops:
                pos = self.fleet.position_m[served]
                batch = apply_stops(batch, pos, stops, self.stops.land_speed_mps)
            t1 = time.perf_counter_ns()
            published = list(range(len(served)))
            self.outputs.serve(batch, published, served)
            fleet_rows = served
        self.sink.on_decisions(batch, published, self.outputs.reasons(batch, published))
        t2 = time.perf_counter_ns()
        self.stats.record(len(items), len(served), t1 - t0, t2 - t1, t2 - t_start)
        return fleet_rows

    def _stops(self, now_ns: int) -> list[Stop]:
        """The active stops; every stop event since the last iteration goes to the sink first
        (so the log holds it before the first decision it binds)."""
        active = self.stops.active()
        for event in self.stops.drain_events():
            self.sink.on_input("stop", STOP_TOPIC, now_ns, StopRecord.of(event))
        return active

    # ------------------------------------------------------------------ status
    def status(self) -> bytes:
        return status_json(self)
