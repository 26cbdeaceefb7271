"""The demo's stop injection: a signed fleet stop mid-run, and the time until every drone held.

`StopInjector` wraps the governed run's `actuate`: at `at_s` of mission time it publishes a
fleet stop (`hold` or `land`) signed with an operator key, exactly as `fleetsafe stop --fleet`
does, then watches the simulated drones' true velocities (the simulator's ground truth, not
their reports) until every one is still (hold: speed at most `HELD_MPS`; land: no horizontal
motion and a descent no faster than the land speed). `release_after_s` releases it again.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt
import zenoh

from supervisor.demo.fleet import Actuate
from supervisor.stops import envelope as env
from supervisor.stops.latch import FLEET, LAND, LAND_SPEED_MPS, Release, Scope, Stop

F64 = npt.NDArray[np.float64]
HELD_MPS = 0.05


class StopInjector:
    def __init__(
        self,
        session: zenoh.Session,
        actuate: Actuate,
        operator: tuple[str, bytes],
        at_s: float,
        action: str = "hold",
        release_after_s: float | None = None,
    ) -> None:
        self.session = session
        self.actuate_inner = actuate
        self.operator_id, self.key = operator
        self.at_s = at_s
        self.action = action
        self.release_after_s = release_after_s
        self.sent_t_s: float | None = None
        self.held_t_s: float | None = None
        self.released_t_s: float | None = None
        self.stop_id = f"demo-{action}-{time.time_ns()}"
        self._seq = 0

    def _seal(self, body: dict[str, object], key_expr: str) -> bytes:
        self._seq += 1
        return env.seal({**body, "seq": self._seq}, self.key, key_expr)

    def __call__(self, t_s: float, pos: F64, vel: F64, cmd: F64, persons: F64) -> F64:
        if self.sent_t_s is None and t_s >= self.at_s:
            stop = Stop(self.stop_id, Scope(FLEET), self.action, "demo stop injection",
                        self.operator_id, time.time_ns())  # fmt: skip
            self.session.put(env.STOP_KEY, self._seal(env.stop_body(stop, 0), env.STOP_KEY))
            self.sent_t_s = t_s
        elif self.sent_t_s is not None and self.held_t_s is None and self._held(vel):
            self.held_t_s = t_s
        if (
            self.release_after_s is not None
            and self.sent_t_s is not None
            and self.released_t_s is None
            and t_s >= self.sent_t_s + self.release_after_s
        ):
            rel = Release(Scope(FLEET), "demo release", self.operator_id, time.time_ns())
            self.session.put(env.RELEASE_KEY, self._seal(env.release_body(rel, 0), env.RELEASE_KEY))
            self.released_t_s = t_s
        return self.actuate_inner(t_s, pos, vel, cmd, persons)

    def _held(self, vel: F64) -> bool:
        if self.action == LAND:
            horizontal = np.hypot(vel[:, 0], vel[:, 1])
            vz = vel[:, 2]
            return bool(
                (horizontal <= HELD_MPS).all() and (vz >= -(LAND_SPEED_MPS + HELD_MPS)).all()
            )
        return bool((np.linalg.norm(vel, axis=1) <= HELD_MPS).all())

    def describe(self) -> str:
        if self.sent_t_s is None:
            return f"  stop injection: not sent (the run ended before {self.at_s:g} s)"
        line = f"  fleet stop ({self.action}) at {self.sent_t_s:.2f} s: "
        if self.held_t_s is None:
            line += "NOT every drone held before the run ended"
        else:
            line += f"every drone held {self.held_t_s - self.sent_t_s:.2f} s later"
        if self.released_t_s is not None:
            line += f"; released at {self.released_t_s:.2f} s"
        return line
