"""The decision loop on the in-memory transport, stepped by hand with a manual clock."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

import pytest

from supervisor.core.clock import ManualClock
from supervisor.core.decision import DecisionBatch
from supervisor.service.config import FleetConfig, parse_config
from supervisor.service.sink import InputKind, InputValue
from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import Bus, InMemoryTransport
from supervisor.shim import envelope
from supervisor.shim.keys import write_key_file
from supervisor.wire import cdr, keys

T0 = 1_800_000_000_000_000_000
MS = 1_000_000


class RecordingSink:
    def __init__(self) -> None:
        self.inputs: list[tuple[str, str]] = []
        self.batches: list[tuple[DecisionBatch, list[int]]] = []
        self.reasons: list[list[str] | None] = []
        self.closed = False

    def on_input(self, kind: InputKind, key: str, recv_ns: int, value: InputValue) -> None:
        self.inputs.append((kind, key))

    def on_decisions(
        self,
        batch: DecisionBatch,
        drone_indices: Sequence[int],
        reasons: Sequence[str] | None = None,
    ) -> None:
        self.batches.append((batch, list(drone_indices)))
        self.reasons.append(None if reasons is None else list(reasons))

    def close(self) -> None:
        self.closed = True

    def health(self) -> dict[str, object]:
        return {"kind": "test", "inputs": len(self.inputs)}


class Rig:
    def __init__(self, config: FleetConfig) -> None:
        self.bus = Bus()
        self.clock = ManualClock(T0)
        self.sink = RecordingSink()
        self.sup = Supervisor(config, InMemoryTransport(self.bus), self.clock, self.sink)
        self.sup.connect()
        self.client = InMemoryTransport(self.bus)
        self.out: list[tuple[str, bytes]] = []
        self.client.subscribe("fleetsafe/drone/**", lambda k, p: self.out.append((k, p)))
        self.client.subscribe("robot/**", lambda k, p: self.out.append((k, p)))

    def put(self, key: str, body: object) -> None:
        payload = body if isinstance(body, bytes) else json.dumps(body).encode()
        self.client.publisher(key)(payload)

    def odom(self, namespace: str, x: float = 0.0) -> None:
        """A ROS 2 drone's odometry (CDR) at (x, 0, 1.3), level and still."""
        odom = cdr.Odometry(
            self.clock.now_ns(), "map", "base", (x, 0.0, 1.3), (0.0, 0.0, 0.0, 1.0),
            cdr.Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        )  # fmt: skip
        self.put(f"{namespace}/odom", cdr.encode_odometry(odom))

    def pose(self, drone: str, x: float = 0.0) -> None:
        self.put(
            keys.pose(drone),
            {
                "stamp_ns": self.clock.now_ns(),
                "position_m": [x, 0.0, 1.3],
                "orientation_wxyz": [1, 0, 0, 0],
                "velocity_mps": [0, 0, 0],
            },
        )

    def cmd(self, drone: str, vx: float) -> None:
        self.put(keys.cmd_vel(drone), {"stamp_ns": self.clock.now_ns(), "velocity_mps": [vx, 0, 0]})

    def persons(self, *xs: float, source: str = "cam") -> None:
        persons = [{"id": f"p{k}", "position_m": [x, 0.0, 0.0]} for k, x in enumerate(xs)]
        self.put(keys.detections(source), {"stamp_ns": self.clock.now_ns(), "persons": persons})

    def limited(self, drone: str) -> list[dict[str, object]]:
        return [json.loads(p) for k, p in self.out if k == keys.cmd_vel_limited(drone)]

    def caps(self, drone: str) -> list[dict[str, object]]:
        return [json.loads(p) for k, p in self.out if k == keys.caps(drone)]


def config(**over: object) -> FleetConfig:
    data: dict[str, object] = {
        "drones": [{"id": "d1"}, {"id": "d2"}, {"id": "d3"}],
        "sources": [{"id": "cam", "timeout_s": 0.5}],
    }
    data.update(over)
    return parse_config(data)


@pytest.fixture
def rig() -> Rig:
    return Rig(config())


def test_command_limited_within_cap_near_person(rig: Rig) -> None:
    rig.persons(3.0)
    rig.pose("d1")
    rig.cmd("d1", 8.0)
    rig.sup.step(tick=False)
    (msg,) = rig.limited("d1")
    v = msg["velocity_mps"]
    assert isinstance(v, list) and isinstance(msg["cap_mps"], float)
    assert 0.0 < msg["cap_mps"] < 8.0
    assert abs(v[0]) <= msg["cap_mps"] and v[0] > 0.0
    assert msg["binding"] in ("force", "separation") and msg["supervisor_id"] == "sup-1"
    (caps,) = rig.caps("d1")
    assert caps["cap_mps"] == msg["cap_mps"] and caps["nearest_person"]["id"] == "p0"  # type: ignore[index]


def test_many_commands_one_decide(rig: Rig) -> None:
    rig.persons(50.0)
    for d in ("d1", "d2", "d3"):
        rig.pose(d)
        rig.cmd(d, 1.0)
    assert rig.sup.step(tick=False) == [0, 1, 2]
    assert rig.sup.stats.iterations == 1 and rig.sup.stats.commands_served == 3
    assert all(len(rig.limited(d)) == 1 for d in ("d1", "d2", "d3"))
    assert rig.limited("d2")[0]["velocity_mps"] == [1.0, 0.0, 0.0]
    kinds = [k for k, _ in rig.sink.inputs]
    assert kinds.count("pose") == 3 and kinds.count("cmd_vel") == 3
    assert rig.sink.batches[-1][1] == [0, 1, 2]


def test_stale_pose_hovers_on_next_tick(rig: Rig) -> None:
    rig.persons(50.0)
    rig.pose("d1")
    rig.cmd("d1", 2.0)
    rig.sup.step(tick=True)
    rig.out.clear()
    rig.clock.advance(150 * MS)
    rig.persons(50.0)
    rig.sup.step(tick=True)
    assert rig.limited("d1") == []  # nothing stale yet (command 150 ms old < 200 ms)
    rig.clock.advance(60 * MS)
    rig.persons(50.0)
    rig.sup.step(tick=True)
    (hover,) = rig.limited("d1")
    assert hover["velocity_mps"] == [0.0, 0.0, 0.0] and hover["binding"] == "pose_stale"
    rig.clock.advance(20 * MS)
    rig.sup.step(tick=True)
    assert len(rig.limited("d1")) == 1  # repeated only every hover_repeat_s
    rig.clock.advance(100 * MS)
    rig.sup.step(tick=True)
    assert len(rig.limited("d1")) == 2


def test_silent_detector_gives_force_cap(rig: Rig) -> None:
    rig.persons(50.0)
    rig.pose("d1")
    rig.cmd("d1", 8.0)
    rig.sup.step(tick=False)
    assert rig.limited("d1")[-1]["binding"] == "platform"
    rig.clock.advance(600 * MS)
    rig.pose("d1")
    rig.cmd("d1", 8.0)
    rig.sup.step(tick=False)
    last = rig.limited("d1")[-1]
    assert last["binding"] == "force"
    assert "cam stale" in str(last["reason"])
    force_cap = rig.caps("d1")[-1]["caps_mps"]["force"]  # type: ignore[index]
    assert last["cap_mps"] == force_cap and 0.0 < force_cap < 8.0


def test_malformed_payload_on_one_drone_leaves_others_served(rig: Rig) -> None:
    rig.persons(50.0)
    for d in ("d1", "d2"):
        rig.pose(d)
    rig.put(keys.cmd_vel("d2"), b'{"stamp_ns": 1, "velocity_mps": [NaN, 0, 0]}')
    rig.put(keys.pose("d3"), b"\x00garbage")
    rig.put(keys.cmd_vel("nobody"), b"{}")
    rig.cmd("d1", 1.5)
    rig.sup.step(tick=True)
    assert rig.limited("d1")[-1]["velocity_mps"] == [1.5, 0.0, 0.0]
    bad = rig.limited("d2")[-1]
    assert bad["velocity_mps"] == [0.0, 0.0, 0.0] and bad["binding"] == "command_invalid"
    assert rig.sup.rejections.total == 3
    status = json.loads(rig.bus.get(keys.status("sup-1")) or b"{}")
    assert status["rejected"]["total"] == 3 and status["accepted"]["cmd_vel"] == 1
    assert [k for k, _ in rig.sink.inputs].count("rejected") == 3
    assert status["recording"]["kind"] == "test"  # the sink's health is part of the status


def test_an_output_that_raises_costs_its_drone_alone(
    rig: Rig, caplog: pytest.LogCaptureFixture
) -> None:
    """d2's publisher raises (a transport gone bad): d1 and d3 still get their limited
    commands and caps in that iteration and the next, the batch is still logged, and the
    status counts d2's failures, logged once, not as a failed iteration."""
    calls = 0

    def broken(payload: bytes) -> None:
        nonlocal calls
        calls += 1
        raise RuntimeError("publisher closed")

    rig.sup.outputs.limited[1] = broken
    rig.persons(50.0)
    for _ in range(2):
        for d in ("d1", "d2", "d3"):
            rig.pose(d)
            rig.cmd(d, 1.0)
        with caplog.at_level("ERROR", logger="fleetsafe.outputs"):
            assert rig.sup.step(tick=True) == [0, 1, 2]
        rig.clock.advance(20 * MS)
    assert calls == 2
    assert [len(rig.limited(d)) for d in ("d1", "d2", "d3")] == [2, 0, 2]
    assert len(rig.caps("d1")) >= 1 and len(rig.caps("d3")) >= 1
    assert [rows for _, rows in rig.sink.batches] == [[0, 1, 2], [0, 1, 2]]
    assert rig.sup.stats.errors == 0 and rig.sup.outputs.published_limited == 4
    assert sum("drone d2" in r.getMessage() for r in caplog.records) == 1
    status = json.loads(rig.sup.status())
    assert status["published"]["failed"] == {"d2": 2}
    assert status["published"]["cmd_vel_limited"] == 4


def test_ros2_twist_round_trip() -> None:
    """A ROS 2 drone's twist comes back scaled to the force cap (no detection source: a person
    may be anywhere), the cap a JSON drone at the same altitude gets, direction and yaw kept."""
    rig = Rig(
        config(
            drones=[{"id": "r1", "codec": "ros2", "ros_namespace": "robot/r1"}, {"id": "d1"}],
            sources=[],
        )
    )
    rig.odom("robot/r1")
    rig.put("robot/r1/cmd_vel", cdr.encode_twist(cdr.Twist((3.0, 1.0, 0.0), (0.0, 0.0, 0.2))))
    rig.pose("d1")  # z = 1.3 m too
    rig.cmd("d1", 8.0)
    rig.sup.step(tick=False)
    reference = rig.limited("d1")[-1]
    assert reference["binding"] == "force", reference
    force_cap = float(reference["cap_mps"])  # type: ignore[arg-type]
    commanded = (3.0**2 + 1.0**2) ** 0.5
    assert 0.0 < force_cap < commanded  # the cap binds this command
    (payload,) = [p for k, p in rig.out if k == "robot/r1/cmd_vel_limited"]
    back = cdr.decode_twist(payload)
    assert back.angular == (0.0, 0.0, 0.2)
    speed = (back.linear[0] ** 2 + back.linear[1] ** 2) ** 0.5
    assert speed == pytest.approx(force_cap, rel=1e-6)
    assert back.linear[0] / back.linear[1] == pytest.approx(3.0)


def test_stop_closes_sink(rig: Rig) -> None:
    rig.sup.stop()
    assert rig.sink.closed


def test_signed_outputs_verify_with_the_drones_key(tmp_path: Path) -> None:
    key = bytes(range(32))
    write_key_file(tmp_path / "d1.key", key)
    rig = Rig(config(drones=[{"id": "d1", "key_file": str(tmp_path / "d1.key")}, {"id": "d2"}]))
    rig.persons(3.0)
    for d in ("d1", "d2"):
        rig.pose(d)
        rig.cmd(d, 4.0)
    rig.sup.step(tick=False)
    (signed,) = [p for k, p in rig.out if k == keys.cmd_vel_limited("d1")]
    opened = envelope.open_envelope(signed, key, "d1")
    assert isinstance(opened, envelope.LimitedCommand) and 0.0 < opened.cap_mps < 4.0
    assert isinstance(envelope.open_envelope(signed, bytes(32), "d1"), envelope.Refusal)
    (caps,) = [p for k, p in rig.out if k == keys.caps("d1")]
    assert isinstance(envelope.open_caps(caps, key, "d1"), envelope.CapsMessage)
    (unsigned,) = [p for k, p in rig.out if k == keys.cmd_vel_limited("d2")]
    assert "mac" not in json.loads(unsigned)


def test_flood_of_bad_payloads_costs_others_nothing(rig: Rig) -> None:
    rig.persons(50.0)
    rig.pose("d1")
    for _ in range(5000):
        rig.put(keys.cmd_vel("d2"), b'{"stamp_ns": "soon", "velocity_mps": [1, 2]}')
    rig.cmd("d1", 1.0)
    assert sorted(rig.sup.step(tick=False)) == [0, 1]  # one iteration: d1 served, d2 refused
    assert rig.limited("d1")[-1]["velocity_mps"] == [1.0, 0.0, 0.0]
    assert rig.sup.inbox.superseded == 4999 and rig.sup.rejections.total == 1


def test_status_names_the_hovering_drones_and_why(rig: Rig) -> None:
    rig.persons(50.0)
    for d in ("d1", "d2", "d3"):
        rig.pose(d)
        rig.cmd(d, 1.0)
    rig.sup.step(tick=True)
    assert json.loads(rig.sup.status())["hovering"]["count"] == 0
    rig.clock.advance(300 * MS)  # poses stale (0.2 s); d3 keeps flying
    rig.pose("d3")
    rig.cmd("d3", 1.0)
    rig.cmd("d1", 1.0)  # a command from a drone whose pose is stale: answered with a hover
    rig.sup.step(tick=True)
    hovering = json.loads(rig.sup.status())["hovering"]
    assert hovering["count"] == 2 and sorted(hovering["drones"]) == ["d1", "d2"]
    assert hovering["by_reason"] == {"pose_stale": 2}
    rig.pose("d1")
    rig.cmd("d1", 1.0)
    rig.sup.step(tick=False)
    assert json.loads(rig.sup.status())["hovering"]["drones"] == ["d2"]


def test_status_reports_the_longest_iteration_and_the_slow_ones(rig: Rig, monkeypatch) -> None:
    """A stalled iteration (here a decide made slow) ages every input by as long; the status
    says how long the longest took and how many took over 50 ms, so an operator can tell a
    stall from a stale drone."""
    import supervisor.service.supervisor as svc

    real = svc.decide

    def slow(*args, **kwargs):
        time.sleep(0.06)
        return real(*args, **kwargs)

    rig.persons(50.0)
    rig.pose("d1")
    rig.cmd("d1", 1.0)
    rig.sup.step(tick=True)
    before = json.loads(rig.sup.status())["loop"]
    monkeypatch.setattr(svc, "decide", slow)
    rig.cmd("d1", 1.0)
    rig.sup.step(tick=False)
    loop = json.loads(rig.sup.status())["loop"]
    assert loop["iterations_over_50_ms"] == before["iterations_over_50_ms"] + 1
    assert loop["max_iteration_ms"] >= 60.0
    # the busy counter took the stalled iteration whole (its rate is the loop's busy fraction)
    assert loop["busy_s"] - before["busy_s"] >= 0.06


def test_the_sink_gets_each_published_rows_reason_as_the_outputs_said_it() -> None:
    """Served commands, a watchdog tick's hovers and caps keepalives, and a ROS 2 drone (whose
    twist carries no reason): the sink is handed one reason per published row, the text the
    drone's limited command or caps said, which `batch.reason` spells."""
    rig = Rig(
        config(drones=[{"id": "d1"}, {"id": "d2"}, {"id": "r1", "codec": "ros2",
                                                     "ros_namespace": "robot/r1"}])
    )  # fmt: skip
    rig.persons(3.0)
    rig.pose("d1")
    rig.pose("d2", x=20.0)
    rig.odom("robot/r1", x=1.0)
    rig.put("robot/r1/cmd_vel", cdr.encode_twist(cdr.Twist((3.0, 0.0, 0.0), (0.0, 0.0, 0.0))))
    rig.cmd("d1", 8.0)
    rig.cmd("d2", 1.0)
    rig.sup.step(tick=False)
    rig.clock.advance(250 * MS)  # every pose stale: the tick hovers d1, d2 and r1
    rig.persons(3.0)
    rig.sup.step(tick=True)
    assert len(rig.sink.batches) == 2
    said = [
        json.loads(p)["reason"]
        for k, p in rig.out
        if k.endswith(("/cmd_vel_limited", "/caps")) and not k.startswith("robot/")
    ]
    for (batch, rows), reasons in zip(rig.sink.batches, rig.sink.reasons, strict=True):
        assert reasons == [batch.reason(r) for r in rows] and len(rows) == 3
        for r, reason in zip(rows, reasons, strict=True):
            if batch.drone_ids[r] != "r1":
                assert reason in said
    assert any("pose stale" in r for r in rig.sink.reasons[-1] or [])
