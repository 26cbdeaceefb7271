"""A supervisor started before it can reach the shims still reads their latched stops back:
it asks again for its first seconds. Two real zenoh peers on loopback: the supervisor's
`ServiceStops` on one, and on the other, connected only after the supervisor's first query, a
holder answering with the signed stop it still holds (as a shim does)."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

import pytest
import zenoh

from supervisor.core.reasons import Binding
from supervisor.core.stopped import apply_stops
from supervisor.service.config import FleetConfig, ZenohConfig, parse_config
from supervisor.service.setup import load_model
from supervisor.service.stops import READBACK_PERIOD_S, READBACK_S, ServiceStops
from supervisor.service.transport import Bus, InMemoryTransport
from supervisor.service.zenoh_transport import ZenohTransport
from supervisor.shim.keys import write_key_file
from supervisor.stops import envelope as env
from tests.core.fleet_builders import Scene, model
from tests.shim.shim_testkit import free_port, hub_config
from tests.shim.stop_kit import stop_payload


def test_a_stop_held_by_a_shim_reached_only_after_start_is_latched(tmp_path: Path) -> None:
    key = os.urandom(32)
    write_key_file(tmp_path / "alice.key", key)
    config = parse_config({
        "drones": [{"id": "d1"}],
        "stops": {"operators": [{"id": "alice", "key_file": str(tmp_path / "alice.key")}]},
    })  # fmt: skip
    port = free_port()
    transport = ZenohTransport(ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",)))
    stops = ServiceStops(config, load_model(config).model)
    try:
        stops.connect(transport, lambda: None)  # its first query: nobody there to answer
        payload = stop_payload(key, "desk-stop")
        conf = hub_config(free_port())
        conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        with zenoh.open(conf) as shim_side:
            holder = shim_side.declare_queryable(
                env.latched_key("shim-d1"),
                lambda q: q.reply(q.key_expr, json.dumps([payload.decode()])),
            )
            deadline = time.monotonic() + 5.0
            active: list[object] = []
            while time.monotonic() < deadline and not active:
                active = stops.active()  # the decision loop's call, each iteration
                time.sleep(0.05)
            holder.undeclare()
        assert [s.stop_id for s in active] == ["desk-stop"]  # type: ignore[attr-defined]
    finally:
        transport.close()


def _sealed_config(tmp_path: Path) -> tuple[bytes, FleetConfig]:
    key = os.urandom(32)
    write_key_file(tmp_path / "alice.key", key)
    write_key_file(tmp_path / "d1.key", os.urandom(32))
    config = parse_config({
        "supervisor_id": "s1",
        "drones": [{"id": "d0"}, {"id": "d1", "key_file": str(tmp_path / "d1.key")}, {"id": "d2"}],
        "stops": {"operators": [{"id": "alice", "key_file": str(tmp_path / "alice.key")}]},
    })  # fmt: skip
    return key, config


class _Clock:
    def __init__(self) -> None:
        self.ns = 1_000_000_000

    def __call__(self) -> int:
        return self.ns


def test_a_sealed_drone_is_held_until_its_shim_answers(tmp_path: Path) -> None:
    key, config = _sealed_config(tmp_path)
    bus = Bus()
    clock = _Clock()
    stops = ServiceStops(config, load_model(config).model, monotonic_ns=clock)
    stops.connect(InMemoryTransport(bus), lambda: None)  # nobody answers yet
    held = stops.active()
    assert [(s.stop_id, s.scope.label, s.action, s.operator_id) for s in held] == [
        ("readback-shim-d1", "drone d1", "hold", "supervisor-s1")
    ]  # d0, d2: no key_file, no shim: not held
    assert stops.unread() == ["shim-d1"] and stops.status()["unread_shims"] == ["shim-d1"]
    assert stops.status()["readback_left_s"] == pytest.approx(READBACK_S)  # how long at most
    assert stops.guard.latch.active() == []  # the supervisor's own hold: not latched
    clock.ns += round(READBACK_PERIOD_S * 1e9)
    assert stops.status()["readback_left_s"] == pytest.approx(READBACK_S - READBACK_PERIOD_S)
    assert [s.stop_id for s in stops.active()] == ["readback-shim-d1"]  # asked again: no answer
    payload = stop_payload(key, "desk-stop")
    bus.queryables[env.latched_key("shim-d1")] = lambda: json.dumps([payload.decode()]).encode()
    clock.ns += round(READBACK_PERIOD_S * 1e9)
    assert [s.stop_id for s in stops.active()] == ["desk-stop"]  # the shim's stop, not the hold
    assert stops.unread() == []
    assert stops.drain_events() != []  # the latched stop is a stop event; the hold never was


def test_an_empty_answer_lifts_the_hold_and_a_malformed_one_keeps_it(tmp_path: Path) -> None:
    _, config = _sealed_config(tmp_path)
    bus = Bus()
    clock = _Clock()
    bus.queryables[env.latched_key("shim-d1")] = lambda: b'{"not": "a list"}'
    stops = ServiceStops(config, load_model(config).model, monotonic_ns=clock)
    stops.connect(InMemoryTransport(bus), lambda: None)
    assert [s.stop_id for s in stops.active()] == ["readback-shim-d1"]
    bus.queryables[env.latched_key("shim-d1")] = lambda: b"[]"
    clock.ns += round(READBACK_PERIOD_S * 1e9)
    assert stops.active() == [] and stops.unread() == []


def test_a_shim_that_never_answers_is_held_only_for_the_read_back_window(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    _, config = _sealed_config(tmp_path)
    clock = _Clock()
    stops = ServiceStops(config, load_model(config).model, monotonic_ns=clock)
    stops.connect(InMemoryTransport(Bus()), lambda: None)
    clock.ns += round(READBACK_S * 1e9) - 1
    assert [s.stop_id for s in stops.active()] == ["readback-shim-d1"]
    clock.ns += 1
    with caplog.at_level(logging.WARNING, logger="fleetsafe.stops"):
        assert stops.active() == []
    assert "no latched stops read back from shim-d1 within 10 s" in caplog.text
    assert stops.unread() == []


def test_the_hold_binds_the_sealed_drone_in_a_decision(tmp_path: Path) -> None:
    _, config = _sealed_config(tmp_path)
    stops = ServiceStops(config, load_model(config).model)
    stops.connect(InMemoryTransport(Bus()), lambda: None)
    s = Scene(model(), 3)  # d0, d1 (sealed, its shim silent), d2
    s.persons([(20.0, 20.0, 0.0)])
    for i in range(3):
        s.pose(i, (2.0 + i, 2.0, 1.5))
        s.command(i, (0.3, 0.0, 0.0))
    out = apply_stops(s.decide(), s.fleet.position_m, stops.active())
    assert out.binding.tolist() == [out.binding[0], Binding.STOP, out.binding[2]]
    assert Binding.STOP not in (out.binding[0], out.binding[2])
    assert out.limited_velocity_mps[1].tolist() == [0.0, 0.0, 0.0]
    assert out.limited_velocity_mps[0].any() and out.limited_velocity_mps[2].any()
    assert out.row(1).reason == "stop readback-shim-d1 (hold drone d1, by supervisor-s1): hold"
