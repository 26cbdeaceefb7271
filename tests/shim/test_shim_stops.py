"""Operator stops obeyed by the shim itself, in real processes on loopback.

Topology as in test_shim_processes.py: this process is the zenoh hub (and the operator's
console: it publishes signed stops and releases, and the drones' poses); the shims and the
stand-in supervisor are separate processes. Figures are printed (run with -s to see them); the
bounds are in shim ticks, not wall-clock time.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from supervisor.stops import envelope as env
from supervisor.stops.latch import LAND, ZONE, Scope
from tests.shim.shim_testkit import (
    Recorder,
    free_port,
    hub_config,
    reap,
    shim_args,
    spawn,
    stop,
    supervisor_args,
    wait_for,
)
from tests.shim.stop_kit import (
    ZONE_POLYGON,
    heartbeat_payload,
    operator_key,
    release_payload,
    stop_payload,
)
from tests.shim.test_shim_processes import make_key, setpoints

TICK_HZ = 20.0


def commanding(rec: Recorder, drone_id: str, since_ns: int) -> bool:
    """The drone's latest setpoint since `since_ns` is a (non-hover) command."""
    got = [s for t, s in setpoints(rec, drone_id) if t >= since_ns]
    return bool(got) and not got[-1]["hover"]


def holding(rec: Recorder, drone_id: str, since_ns: int) -> bool:
    got = [s for t, s in setpoints(rec, drone_id) if t >= since_ns]
    return bool(got) and got[-1]["hover"]


def obeyed_at(rig: Rig, drone_id: str, since_ns: int) -> int:
    """Receive time here of the drone's first landing setpoint after `since_ns`."""
    return min(
        t for t, s in setpoints(rig.rec, drone_id) if t >= since_ns and s["velocity_mps"][2] < 0
    )


def moving_after(rec: Recorder, drone_id: str, since_ns: int) -> int:
    """Setpoints with a non-zero velocity received after `since_ns`."""
    return sum(1 for t, s in setpoints(rec, drone_id) if t >= since_ns and any(s["velocity_mps"]))


class Rig:
    """Shims (with operator keys), a stand-in supervisor, and the hub's publishers."""

    def __init__(self, tmp_path: Path, drones: list[str], *shim_extra: str) -> None:
        self.tmp = tmp_path
        self.port = free_port()
        self.drones = drones
        self.keys = {d: make_key(tmp_path, d)[0] for d in drones}
        self.op_path, self.op_key = operator_key(tmp_path, "alice")
        self.panel_path, self.panel_key = operator_key(tmp_path, "panel")
        self.extra = shim_extra
        self.rec = Recorder()
        self.poses: dict[str, tuple[float, float, float]] = {d: (8.0, 8.0, 1.0) for d in drones}
        self._stop = threading.Event()
        self.shims: dict[str, Any] = {}
        self.sup: Any = None

    def __enter__(self) -> Rig:
        self.hub = zenoh.open(hub_config(self.port))
        self.subs = [self.hub.declare_subscriber("fleetsafe/sim/*/setpoint", self.rec)]
        self.pose_thread = threading.Thread(target=self._publish_poses, daemon=True)
        self.pose_thread.start()
        for d in self.drones:
            self.start_shim(d)
        self.start_supervisor()
        for d in self.drones:
            assert wait_for(lambda d=d: commanding(self.rec, d, 0), 20.0), self.logs()
        return self

    def start_shim(self, d: str) -> None:
        args = shim_args(
            d, self.keys[d], self.port, "--tick-hz", str(TICK_HZ),
            "--operator-key", f"alice={self.op_path}",
            "--stop-only-key", f"panel={self.panel_path}", *self.extra,
        )  # fmt: skip
        self.shims[d] = spawn(args, self.tmp / f"shim-{d}.log")

    def start_supervisor(self) -> None:
        args = supervisor_args(self.port, self.keys, "--rate-hz", "50")
        self.sup = spawn(args, self.tmp / "sup.log")

    def _publish_poses(self) -> None:
        while not self._stop.is_set():
            for d, pos in list(self.poses.items()):
                body = {"drone_id": d, "stamp_ns": time.time_ns(), "position_m": list(pos),
                        "orientation_wxyz": [1, 0, 0, 0], "velocity_mps": [0, 0, 0]}  # fmt: skip
                self.hub.put(f"fleetsafe/drone/{d}/pose", json.dumps(body))
            self._stop.wait(0.02)

    def put(self, key: str, payload: bytes) -> int:
        t = time.monotonic_ns()
        self.hub.put(key, payload)
        return t

    def final_status(self, d: str) -> dict[str, Any]:
        out = stop(self.shims[d])
        result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
        return result

    def logs(self) -> str:
        return "\n".join(p.read_text()[-1500:] for p in self.tmp.glob("*.log"))

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self.pose_thread.join(timeout=2.0)
        for p in [*self.shims.values(), self.sup]:
            if p is not None:
                reap(p)
        for s in self.subs:
            s.undeclare()
        self.hub.close()


def test_a_fleet_stop_holds_every_drone_within_one_tick_of_arrival(tmp_path: Path) -> None:
    with Rig(tmp_path, ["d1", "d2", "d3"]) as rig:
        t0 = rig.put(env.STOP_KEY, stop_payload(rig.op_key, "all-hold"))
        for d in rig.drones:
            assert wait_for(lambda d=d: holding(rig.rec, d, t0), 5.0), rig.logs()
        time.sleep(0.3)  # the supervisor keeps commanding: the shims keep holding
        t1 = time.monotonic_ns()
        time.sleep(0.3)
        assert all(moving_after(rig.rec, d, t1) == 0 for d in rig.drones)
        statuses = {d: rig.final_status(d) for d in rig.drones}
    for d, st in statuses.items():
        obeyed = st["stop_obeyed"]["all-hold"]
        print(f"{d}: fleet stop obeyed {obeyed['after_ms']:.2f} ms after arrival, "
              f"on tick {obeyed['ticks']:.0f} after it (tick {1000 / TICK_HZ:.0f} ms)")  # fmt: skip
        assert obeyed["ticks"] <= 1
        assert st["stops"]["active"][0]["stop_id"] == "all-hold"


def test_a_zone_stop_holds_only_the_drones_inside_and_those_that_enter(tmp_path: Path) -> None:
    with Rig(tmp_path, ["d1", "d2"]) as rig:
        rig.poses["d1"] = (1.0, 1.0, 1.0)  # inside the zone
        time.sleep(0.2)
        zone = Scope(ZONE, "bay-a", ZONE_POLYGON, (0.0, 3.0))
        t0 = rig.put(env.STOP_KEY, stop_payload(rig.op_key, "bay-a-hold", zone))
        assert wait_for(lambda: holding(rig.rec, "d1", t0), 5.0), rig.logs()
        time.sleep(0.3)
        assert commanding(rig.rec, "d2", t0)  # outside: flies on
        t1 = time.monotonic_ns()
        rig.poses["d2"] = (3.5, 2.0, 1.0)  # d2 enters the stopped zone
        assert wait_for(lambda: holding(rig.rec, "d2", t1), 5.0), rig.logs()
        entered_ms = (
            min(t for t, s in setpoints(rig.rec, "d2") if t >= t1 and s["hover"]) - t1
        ) / 1e6
        print(f"d2 held {entered_ms:.1f} ms after its pose entered the zone")
        t2 = time.monotonic_ns()
        time.sleep(0.3)
        assert moving_after(rig.rec, "d1", t2) == 0 and moving_after(rig.rec, "d2", t2) == 0


def test_a_stop_holds_with_the_supervisor_killed_and_across_its_restart(tmp_path: Path) -> None:
    with Rig(tmp_path, ["d1", "d2"]) as rig:
        t0 = rig.put(env.STOP_KEY, stop_payload(rig.op_key, "all-land", action=LAND))
        reap(rig.sup)  # kill -9 the supervisor
        time.sleep(0.6)  # past the TTL: without the shim's own latch this would be a TTL hover
        t1 = time.monotonic_ns()
        time.sleep(0.3)
        for d in rig.drones:
            landing = [s for t, s in setpoints(rig.rec, d) if t >= t1]
            assert landing and all(s["velocity_mps"] == [0.0, 0.0, -0.3] for s in landing)
        rig.start_supervisor()  # a new supervisor commands again: the latch holds
        t2 = time.monotonic_ns()
        time.sleep(1.0)
        for d in rig.drones:
            after = [s for t, s in setpoints(rig.rec, d) if t >= t2]
            assert after and all(s["velocity_mps"] == [0.0, 0.0, -0.3] for s in after)
        statuses = {d: rig.final_status(d) for d in rig.drones}
    for d, st in statuses.items():
        assert st["mode"] == "stop_land" and st["accepted"] > 0
        obeyed = st["stop_obeyed"]["all-land"]
        print(f"{d}: land stop obeyed {obeyed['after_ms']:.2f} ms after arrival "
              f"({(obeyed_at(rig, d, t0) - t0) / 1e6:.1f} ms to the setpoint seen here); "
              "landing on with the supervisor killed and restarted")  # fmt: skip


def test_forged_replayed_and_unauthorized_releases_are_refused(tmp_path: Path) -> None:
    with Rig(tmp_path, ["d1"]) as rig:
        rig.put(env.STOP_KEY, stop_payload(rig.op_key, "first"))
        assert wait_for(lambda: holding(rig.rec, "d1", 0), 5.0)
        good = release_payload(rig.op_key)
        t_rel = rig.put(env.RELEASE_KEY, good)
        assert wait_for(lambda: commanding(rig.rec, "d1", t_rel), 5.0), rig.logs()
        t0 = rig.put(env.STOP_KEY, stop_payload(rig.op_key, "second"))
        assert wait_for(lambda: holding(rig.rec, "d1", t0), 5.0)
        rig.put(env.RELEASE_KEY, good)  # replayed
        rig.put(env.RELEASE_KEY, release_payload(b"\x00" * 32))  # forged
        rig.put(env.RELEASE_KEY, release_payload(rig.panel_key, op="panel"))  # no release right
        rig.put(env.RELEASE_KEY, release_payload(rig.op_key, op="mallory"))  # unknown operator
        t1 = time.monotonic_ns()
        time.sleep(0.5)
        assert moving_after(rig.rec, "d1", t1) == 0 and holding(rig.rec, "d1", t1)
        t2 = rig.put(env.RELEASE_KEY, release_payload(rig.op_key))
        assert wait_for(lambda: commanding(rig.rec, "d1", t2), 5.0), rig.logs()
        st = rig.final_status("d1")
    refusals = st["stops"]["refusals"]
    print(f"refused: {refusals}")
    assert refusals == {
        "release:replayed": 1,
        "release:bad_mac": 1,
        "release:unauthorized": 1,
        "release:unknown_operator": 1,
    }


def test_a_silent_interlock_heartbeat_applies_its_stop_within_its_timeout(tmp_path: Path) -> None:
    timeout_ms = 300.0
    with Rig(tmp_path, ["d1"]) as rig:
        key = env.heartbeat_key("panel")
        for _ in range(10):  # the interlock speaks: the drone flies
            rig.put(key, heartbeat_payload(rig.panel_key, "panel", timeout_ms))
            time.sleep(0.05)
        assert commanding(rig.rec, "d1", time.monotonic_ns() - 100_000_000)
        t_last = time.monotonic_ns()  # ... then goes silent
        assert wait_for(lambda: holding(rig.rec, "d1", t_last), 5.0), rig.logs()
        st = rig.final_status("d1")
    silent = next(iter(st["interlock_stops"].values()))
    print(
        f"interlock silent: stop latched at {silent['silent_ms']:.1f} ms of silence "
        f"(timeout {timeout_ms:.0f} ms; previous tick at {silent['silent_prev_tick_ms']:.1f})"
    )
    assert silent["silent_prev_tick_ms"] <= timeout_ms < silent["silent_ms"]
