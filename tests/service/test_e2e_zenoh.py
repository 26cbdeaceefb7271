"""End to end over real zenoh: `fleetsafe run` in a subprocess, this test as the fleet."""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from supervisor.service.config import FleetConfig, parse_config
from supervisor.service.process import SupervisorProcess, free_port
from supervisor.wire import cdr, keys

WATCHDOG_PERIOD_S = 0.02
POSE_TIMEOUT_S = 0.3
COMMAND_TIMEOUT_S = 0.2  # the default (`timeouts.command_s`), deliberately not set below
# a drone heard once, long ago: hovering from then on, its hover re-sent on every watchdog tick,
# so the stamps of its hovers are the supervisor's ticks (the control of the stale tests)
WITNESS = "w1"


class Fleet:
    """A test client: publishes inputs, collects everything the supervisor sends."""

    def __init__(self, session: zenoh.Session) -> None:
        self.s = session
        self.lock = threading.Lock()
        self.got: list[tuple[float, str, bytes]] = []
        self.subs = [
            session.declare_subscriber("fleetsafe/drone/**", self._on),
            session.declare_subscriber("ros/**", self._on),
        ]

    def _on(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.got.append((time.monotonic(), str(sample.key_expr), sample.payload.to_bytes()))

    def put(self, key: str, body: object) -> None:
        self.s.put(key, body if isinstance(body, bytes) else json.dumps(body))

    def pose(self, drone: str, x: float = 0.0) -> int:
        stamp = time.time_ns()
        self.put(
            keys.pose(drone),
            {
                "stamp_ns": stamp,
                "position_m": [x, 0.0, 1.3],
                "orientation_wxyz": [1, 0, 0, 0],
                "velocity_mps": [0, 0, 0],
            },
        )
        return stamp

    def cmd(self, drone: str, vx: float) -> int:
        stamp = time.time_ns()
        self.put(keys.cmd_vel(drone), {"stamp_ns": stamp, "velocity_mps": [vx, 0.0, 0.0]})
        return stamp

    def answer(self, drone: str, cmd_stamp_ns: int, timeout_s: float = 3.0) -> dict[str, object]:
        """The limited command that answered the command stamped `cmd_stamp_ns`."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for _, m in self.messages(keys.cmd_vel_limited(drone)):
                if m["cmd_stamp_ns"] == cmd_stamp_ns:
                    return m
            time.sleep(0.005)
        raise AssertionError(f"no answer to {drone}'s command {cmd_stamp_ns}")

    def persons(self, *xs: float) -> None:
        persons = [{"id": f"p{k}", "position_m": [x, 0.0, 0.0]} for k, x in enumerate(xs)]
        self.put(keys.detections("cam"), {"stamp_ns": time.time_ns(), "persons": persons})

    def messages(self, key: str) -> list[tuple[float, dict[str, object]]]:
        with self.lock:
            return [(t, json.loads(p)) for t, k, p in self.got if k == key]

    def raw(self, key: str) -> list[bytes]:
        with self.lock:
            return [p for _, k, p in self.got if k == key]

    def wait_for(
        self, key: str, n: int, timeout_s: float = 3.0
    ) -> list[tuple[float, dict[str, object]]]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.messages(key)
            if len(m) >= n:
                return m
            time.sleep(0.005)
        return self.messages(key)

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def _running(config: FleetConfig) -> Iterator[tuple[SupervisorProcess, zenoh.Session]]:
    with SupervisorProcess(config) as sp:
        session = sp.open_client()
        try:
            yield sp, session
        finally:
            session.close()
        assert sp.stop() == 0, sp.log()  # SIGTERM: a clean exit


@pytest.fixture(scope="module")
def supervisor() -> Iterator[tuple[SupervisorProcess, zenoh.Session]]:
    port = free_port()
    config = parse_config(
        {
            "supervisor_id": "e2e",
            "drones": [{"id": f"e{k}"} for k in range(1, 7)]
            + [{"id": "r1", "codec": "ros2", "ros_namespace": "ros/r1"}, {"id": WITNESS}],
            "sources": [{"id": "cam", "timeout_s": 0.5}],
            "timeouts": {"pose_s": POSE_TIMEOUT_S},
            "watchdog_hz": 1.0 / WATCHDOG_PERIOD_S,
            # hovers re-sent on every watchdog tick: their stamps measure the ticks (the control)
            "hover_repeat_s": WATCHDOG_PERIOD_S / 2,
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        }
    )
    yield from _running(config)


@pytest.fixture
def fleet(supervisor: tuple[SupervisorProcess, zenoh.Session]) -> Iterator[Fleet]:
    f = Fleet(supervisor[1])
    yield f
    f.close()


def test_limited_command_within_cap_at_every_step(fleet: Fleet) -> None:
    for k in range(25):
        x = -6.0 + 0.25 * k  # approaching a person at x = 0
        fleet.persons(0.0)
        fleet.pose("e1", x)
        fleet.cmd("e1", 8.0)
        time.sleep(0.02)
    msgs = fleet.wait_for(keys.cmd_vel_limited("e1"), 25)
    assert len(msgs) >= 25
    caps = []
    for _, m in msgs:
        v = m["velocity_mps"]
        assert isinstance(v, list)
        cap = float(m["cap_mps"])  # type: ignore[arg-type]
        assert math.hypot(*v) <= cap + 1e-12
        caps.append(cap)
    assert caps[-1] < caps[0] and caps[-1] < 8.0  # the cap tightens as the person nears
    assert any(m["binding"] in ("force", "separation") for _, m in msgs)
    assert fleet.messages(keys.caps("e1")), "caps are published with commands"


def _witness(fleet: Fleet) -> None:
    """Make WITNESS heard and stale at once (inputs stamped 1 s ago): it hovers from the next
    tick on, re-sent on every tick."""
    stamp = time.time_ns() - 1_000_000_000
    pose = {"stamp_ns": stamp, "position_m": [9.0, 9.0, 1.3], "orientation_wxyz": [1, 0, 0, 0],
            "velocity_mps": [0, 0, 0]}  # fmt: skip
    fleet.put(keys.pose(WITNESS), pose)
    fleet.put(keys.cmd_vel(WITNESS), {"stamp_ns": stamp, "velocity_mps": [0.0, 0.0, 0.0]})


def _first_stale(
    fleet: Fleet, drone: str, binding: str, since_ns: int, timeout_s: float
) -> dict[str, object]:
    """The first output for `drone` stamped at or after `since_ns` with `binding`, once the
    witness's hovers have stamped the ticks 0.1 s past it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        stale = [
            m
            for _, m in fleet.messages(keys.cmd_vel_limited(drone))
            if int(m["stamp_ns"]) >= since_ns and m["binding"] == binding  # type: ignore[call-overload]
        ]
        if stale and _ticks(fleet)[-1:] >= [int(stale[0]["stamp_ns"]) + 100_000_000]:  # type: ignore[call-overload]
            return stale[0]
        time.sleep(0.005)
    raise AssertionError(f"no {binding} output for {drone} after {since_ns}")


def _ticks(fleet: Fleet) -> list[int]:
    """The supervisor's watchdog ticks seen so far: its stamps of the witness's hovers."""
    msgs = fleet.messages(keys.cmd_vel_limited(WITNESS))
    return sorted({int(m["stamp_ns"]) for _, m in msgs if m["binding"] != "platform"})  # type: ignore[call-overload]


def _within_one_tick(fleet: Fleet, stale: dict[str, object], stale_at_ns: int) -> float:
    """Decided on the first watchdog tick after the timeout: the tick before the one that
    decided it (the witness's last hover before it, in this run) came before the timeout (1 ms
    for the clocks' rounding), however long the ticks were on a loaded machine. Returns how
    late after the timeout it was decided, in seconds."""
    decided_ns = int(stale["stamp_ns"])  # type: ignore[call-overload]
    before = [t for t in _ticks(fleet) if t < decided_ns]
    assert before, "the witness shows no tick before the stale output"
    late_s = (decided_ns - stale_at_ns) * 1e-9
    tick_s = (decided_ns - before[-1]) * 1e-9
    assert before[-1] <= stale_at_ns + 1_000_000, (late_s, tick_s)  # no tick in between
    assert 0.0 < late_s <= tick_s + 0.001, (late_s, tick_s)
    return late_s


def test_stale_pose_hovers_within_one_watchdog_period(fleet: Fleet) -> None:
    _witness(fleet)
    for _ in range(5):
        fleet.persons(50.0)
        last_pose_ns = fleet.pose("e2")
        fleet.cmd("e2", 1.0)
        time.sleep(0.02)
    stale_at_ns = last_pose_ns + int(POSE_TIMEOUT_S * 1e9)
    hover = _first_stale(fleet, "e2", "pose_stale", last_pose_ns, POSE_TIMEOUT_S + 3.0)
    # The supervisor stamps each output with its clock (this host's)
    assert hover["velocity_mps"] == [0.0, 0.0, 0.0]
    late_s = _within_one_tick(fleet, hover, stale_at_ns)
    print(f"\nstale pose: hover {late_s * 1e3:.1f} ms after the timeout")


def test_stale_command_gives_zero_within_one_watchdog_period(fleet: Fleet) -> None:
    """The planner goes quiet while the pose stays fresh: after the default command timeout
    (0.2 s) the drone gets zero, never its last command again."""
    _witness(fleet)
    for _ in range(10):
        fleet.persons(50.0)
        fleet.pose("e6")
        last_cmd_ns = fleet.cmd("e6", 1.0)
        time.sleep(0.02)
    end = time.monotonic() + COMMAND_TIMEOUT_S + 0.8
    while time.monotonic() < end:  # fresh poses, no commands
        fleet.persons(50.0)
        fleet.pose("e6")
        time.sleep(0.02)
    stale_at_ns = last_cmd_ns + int(COMMAND_TIMEOUT_S * 1e9)
    zero = _first_stale(fleet, "e6", "command_stale", last_cmd_ns, 3.0)
    assert zero["velocity_mps"] == [0.0, 0.0, 0.0]
    late_s = _within_one_tick(fleet, zero, stale_at_ns)
    after = [
        m
        for _, m in fleet.messages(keys.cmd_vel_limited("e6"))
        if int(m["stamp_ns"]) > int(zero["stamp_ns"])  # type: ignore[call-overload]
    ]
    assert after and all(m["velocity_mps"] == [0.0, 0.0, 0.0] for m in after)
    assert all(m["binding"] == "command_stale" for m in after)  # never its last command again
    print(f"\nstale command: zero {late_s * 1e3:.1f} ms after the timeout")


def test_silent_detector_gives_force_cap(fleet: Fleet) -> None:
    fleet.persons(50.0)
    fleet.pose("e3")
    first = fleet.answer("e3", fleet.cmd("e3", 8.0))
    assert first["binding"] == "platform"
    time.sleep(0.6)  # the source's timeout is 0.5 s
    fleet.pose("e3")
    last = fleet.answer("e3", fleet.cmd("e3", 8.0))
    assert last["binding"] == "force" and "cam stale" in str(last["reason"])
    time.sleep(0.05)
    caps = fleet.messages(keys.caps("e3"))[-1][1]
    assert caps["stale_source"] == "cam"
    assert last["cap_mps"] == caps["caps_mps"]["force"]  # type: ignore[index]
    assert 0.0 < float(last["cap_mps"]) < 8.0  # type: ignore[arg-type]


def test_nan_on_one_drone_leaves_others_served(fleet: Fleet) -> None:
    for _ in range(10):
        fleet.persons(50.0)
        fleet.pose("e4")
        fleet.pose("e5")
        fleet.put(keys.cmd_vel("e5"), b'{"stamp_ns": 1, "velocity_mps": [NaN, 0, 0]}')
        fleet.put(keys.pose("e5"), b"not json at all")
        fleet.cmd("e4", 1.0)
        time.sleep(0.02)
    good = fleet.wait_for(keys.cmd_vel_limited("e4"), 10)
    assert len(good) >= 10
    served = [m for _, m in good if m["binding"] == "platform"]
    assert len(served) >= 8 and all(m["velocity_mps"] == [1.0, 0.0, 0.0] for m in served)
    bad = fleet.messages(keys.cmd_vel_limited("e5"))
    assert bad and all(m["velocity_mps"] == [0.0, 0.0, 0.0] for _, m in bad)
    replies = list(fleet.s.get(keys.status("e2e"), timeout=2.0))
    status = json.loads(replies[0].ok.payload.to_bytes())  # type: ignore[union-attr]
    # Each bad payload was refused and counted, unless a newer input on its key replaced it in
    # the inbox first (a host stall of > 20 ms here; counted as superseded, never decoded).
    rejected, superseded = status["rejected"]["by_kind"], status["loop"]["inbox_superseded"]
    assert rejected["cmd_vel"] >= 1 and rejected["pose"] >= 1
    assert rejected["cmd_vel"] + superseded >= 10 and rejected["pose"] + superseded >= 10
    assert status["loop"]["errors"] == 0


def test_ros2_cdr_twist_round_trips(fleet: Fleet) -> None:
    fleet.persons(50.0)
    odom = cdr.Odometry(
        time.time_ns(), "map", "base_link", (0.0, 0.0, 1.3), (0.0, 0.0, 0.0, 1.0),
        cdr.Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    )  # fmt: skip
    fleet.put("ros/r1/odom", cdr.encode_odometry(odom))
    fleet.put("ros/r1/cmd_vel", cdr.encode_twist(cdr.Twist((0.4, -0.2, 0.1), (0.0, 0.0, 0.3))))
    want = cdr.Twist((0.4, -0.2, 0.1), (0.0, 0.0, 0.3))
    zero = cdr.Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    deadline = time.monotonic() + 3.0
    answers: list[cdr.Twist] = []
    while time.monotonic() < deadline:
        answers = [cdr.decode_twist(p) for p in fleet.raw("ros/r1/cmd_vel_limited")]
        if any(a != zero for a in answers):
            break
        time.sleep(0.005)
    # zeros may come first: the watchdog's "no command yet" between the odometry and the Twist
    assert [a for a in answers if a != zero][:1] == [want], answers


def test_liveliness_token_and_status(fleet: Fleet) -> None:
    tokens = [
        str(r.ok.key_expr) for r in fleet.s.liveliness().get(keys.alive("e2e"), timeout=2.0) if r.ok
    ]
    assert tokens == [keys.alive("e2e")]
    (reply,) = list(fleet.s.get(keys.status("e2e"), timeout=2.0))
    assert reply.ok is not None
    status = json.loads(reply.ok.payload.to_bytes())
    assert status["drones"] == 8 and status["policy"] == "default"  # e1-e6, r1, the witness
    # the running loop counts its busy wall time: some, and never more than it has run
    assert 0.0 < status["loop"]["busy_s"] < status["uptime_s"]
    # and, on Linux, its thread's time on a CPU and waiting for one, from its schedstat: its
    # CPU time is some and less than it has run; waiting is never negative
    if sys.platform == "linux":
        loop = status["loop"]
        assert 0.0 < loop["thread_on_cpu_s"] < status["uptime_s"]
        assert 0.0 <= loop["thread_waiting_for_cpu_s"] < status["uptime_s"]


@pytest.fixture(scope="module")
def unwatched() -> Iterator[tuple[SupervisorProcess, zenoh.Session]]:
    """A supervisor with no detection source configured at all."""
    port = free_port()
    config = parse_config(
        {
            "supervisor_id": "e2e-unwatched",
            "drones": [{"id": "u1"}],
            "sources": [],
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        }
    )
    yield from _running(config)


def test_no_configured_source_gives_the_force_cap(
    unwatched: tuple[SupervisorProcess, zenoh.Session],
) -> None:
    """Nobody watching means a person may be anywhere: the force cap, flagged, from the first
    command on, never the platform's speed."""
    fleet = Fleet(unwatched[1])
    try:
        fleet.pose("u1")
        answer = fleet.answer("u1", fleet.cmd("u1", 8.0))
        time.sleep(0.05)
        caps = fleet.messages(keys.caps("u1"))[-1][1]
    finally:
        fleet.close()
    assert answer["binding"] == "force", answer
    force_cap = caps["caps_mps"]["force"]  # type: ignore[index]
    assert answer["cap_mps"] == force_cap and 0.0 < float(force_cap) < 8.0
    assert math.hypot(*answer["velocity_mps"]) == pytest.approx(force_cap)  # type: ignore[misc]
    assert "no_sources" in str(answer.get("flags", "")) + str(caps.get("flags", "")), (answer, caps)
