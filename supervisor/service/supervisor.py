"""The supervisor: inputs in, one vectorized decision per loop iteration, outputs out.

One thread runs the loop. Each iteration drains the inbox (the newest input per key that
arrived since the last iteration), applies it to the state, and, if any command arrived or the
watchdog tick is due, calls `decide` once with the freshest state: for the drones whose command
arrived (between ticks), or for the whole fleet (on a tick). It then publishes a limited command
for every drone whose command arrived, plus the watchdog's hovers and caps keepalives. Under
load one `decide` serves many commands, which is what lets one Python process keep up with a
large fleet; under overload, older inputs are superseded rather than queued.
"""

from __future__ import annotations

import logging
import threading
import time

from supervisor.core.clock import Clock, SystemClock
from supervisor.core.engine import decide
from supervisor.service import setup
from supervisor.service.config import FleetConfig
from supervisor.service.inbox import Inbox
from supervisor.service.ingest import Ingest
from supervisor.service.outputs import Outputs
from supervisor.service.rejections import Rejections
from supervisor.service.sink import DecisionSink, NullSink
from supervisor.service.status import LoopStats, status_json
from supervisor.service.transport import Transport
from supervisor.wire import keys

log = logging.getLogger("fleetsafe.service")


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
        self.outputs = Outputs(config, transport)
        self.stats = LoopStats()
        self.period_s = 1.0 / config.watchdog_hz
        self.started_ns = self.clock.now_ns()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._next_tick = time.monotonic()

    # ------------------------------------------------------------------ wiring
    def connect(self) -> None:
        """Subscribe, declare the status queryable and the liveliness token."""
        push = self.inbox.push
        t = self.transport
        t.subscribe(keys.ALL_POSES, lambda k, p: push("pose", k, p))
        t.subscribe(keys.ALL_COMMANDS, lambda k, p: push("cmd_vel", k, p))
        t.subscribe(keys.ALL_DETECTIONS, lambda k, p: push("detections", k, p))
        for d in self.config.drones:
            if d.codec == "ros2" and d.ros_namespace:
                t.subscribe(keys.ros_odom(d.ros_namespace), lambda k, p: push("pose", k, p))
                t.subscribe(keys.ros_cmd_vel(d.ros_namespace), lambda k, p: push("cmd_vel", k, p))
        sid = self.config.supervisor_id
        t.queryable(keys.status(sid), self.status)
        t.liveliness_token(keys.alive(sid))

    def start(self) -> None:
        self.connect()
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
        self._stop.set()
        self.inbox.wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.sink.close()

    # ------------------------------------------------------------------ the loop
    def _run(self) -> None:
        while not self._stop.is_set():
            self.inbox.wait(max(0.0, self._next_tick - time.monotonic()))
            if self._stop.is_set():
                break
            tick = time.monotonic() >= self._next_tick
            if tick:
                self._next_tick += self.period_s
                if self._next_tick < time.monotonic():  # fell behind: do not burst ticks
                    self._next_tick = time.monotonic() + self.period_s
            try:
                self.step(tick)
            except Exception:  # never let one bad iteration kill the service
                self.stats.errors += 1
                log.exception("decision loop iteration failed")

    def step(self, tick: bool) -> list[int]:
        """One iteration (tests call it directly with a manual clock). Returns the fleet rows
        it published for. The sink gets the batch and the batch rows published."""
        items = self.inbox.drain()
        served = self.ingest.process(items) if items else []
        if not served and not tick:
            return []
        t0 = time.perf_counter_ns()
        now = self.clock.now_ns()
        persons = self.detections.snapshot(now)
        model, timeouts = self.loaded.model, self.loaded.timeouts
        if tick:  # the whole fleet: the watchdog looks at every drone
            batch = decide(model, self.fleet, persons, now, timeouts)
            t1 = time.perf_counter_ns()
            self.outputs.serve(batch, served, served)
            published = served + self.outputs.watchdog(batch, served)
            fleet_rows = published  # a whole-fleet batch: batch rows are fleet rows
            self.stats.ticks += 1
        else:  # only the drones whose command arrived
            batch = decide(model, self.fleet, persons, now, timeouts, rows=served)
            t1 = time.perf_counter_ns()
            published = list(range(len(served)))
            self.outputs.serve(batch, published, served)
            fleet_rows = served
        self.sink.on_decisions(batch, published)
        self.stats.record(len(items), len(served), t1 - t0, time.perf_counter_ns() - t1)
        return fleet_rows

    # ------------------------------------------------------------------ status
    def status(self) -> bytes:
        return status_json(self)
