"""The shim node's count of ticks to obey a stop: a stop arriving while a tick is sending its
setpoint to the autopilot is obeyed on the next tick, and counted so (a real session on
loopback; the stop published on it from inside the autopilot's send, so the race the
loaded box used to hit now and then is made to happen every time)."""

from __future__ import annotations

import os
import time

import zenoh

from supervisor.shim.node import ShimNode
from supervisor.shim.stop_obey import ShimStops
from supervisor.shim.watchdog import Watchdog
from supervisor.stops import envelope as stop_env
from supervisor.stops.guard import StopGuard
from supervisor.stops.latch import FLEET, HOLD, Scope, Stop
from tests.shim.shim_testkit import KEY, free_port, hub_config


class _StopDuringSend:
    """An autopilot that, on its first send, has a fleet stop published and waits until the
    node has taken it in (its callback runs while this tick is still sending)."""

    def __init__(self, session: zenoh.Session, op_key: bytes) -> None:
        self.session, self.op_key = session, op_key
        self.node: ShimNode | None = None
        self.sent = 0

    def _send(self) -> None:
        self.sent += 1
        if self.sent != 1 or self.node is None:
            return
        stop = Stop("s-1", Scope(FLEET), HOLD, "test", "alice", time.time_ns())
        self.session.put(
            stop_env.STOP_KEY,
            stop_env.seal(stop_env.stop_body(stop, 1), self.op_key, stop_env.STOP_KEY),
        )
        deadline = time.monotonic() + 5.0
        while "s-1" not in self.node._stop_arrivals and time.monotonic() < deadline:
            time.sleep(0.001)
        assert "s-1" in self.node._stop_arrivals, "the stop did not arrive"

    def send_velocity(self, velocity_mps: object, yaw_rate_rps: float, now_ns: int) -> None:
        self._send()

    def hover(self, now_ns: int) -> None:
        self._send()

    def close(self) -> None:
        return None


def test_a_stop_arriving_during_a_tick_is_obeyed_and_counted_on_the_next() -> None:
    op_key = os.urandom(32)
    verifier = stop_env.Verifier({"alice": stop_env.Principal("alice", (op_key,))})
    conf = hub_config(free_port())
    with zenoh.open(conf) as session:
        pilot = _StopDuringSend(session, op_key)
        node = ShimNode(
            session, Watchdog("d1", KEY), pilot, tick_hz=20.0,
            stops=ShimStops("d1", StopGuard(verifier)),
        )  # fmt: skip
        pilot.node = node
        try:
            first = node.step(time.monotonic_ns())  # the stop arrives while this one sends
            assert first.stop_id is None
            second = node.step(time.monotonic_ns())
            assert second.hover and second.stop_id == "s-1"
            assert node.stop_obeyed["s-1"]["ticks"] == 1
        finally:
            node.close()
