"""The supervisor's operator stops on the in-memory transport, stepped by hand."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from supervisor.service.config import ConfigError, parse_config
from supervisor.shim.keys import write_key_file
from supervisor.stops import envelope as env
from supervisor.stops.latch import DRONE, LAND, ZONE, Scope
from supervisor.stops.record import STOP_TOPIC, StopRecord
from tests.service.test_supervisor_loop import T0, Rig
from tests.shim.stop_kit import release_payload, stop_payload

MS = 1_000_000


def stops_rig(tmp_path: Path, **stops: object) -> tuple[Rig, bytes]:
    key = os.urandom(32)
    write_key_file(tmp_path / "alice.key", key)
    data = {
        "policy": "warehouse-altitude",
        "drones": [{"id": "d1"}, {"id": "d2"}, {"id": "d3"}],
        "sources": [{"id": "cam", "timeout_s": 0.5}],
        "stops": {"operators": [{"id": "alice", "key_file": str(tmp_path / "alice.key")}]} | stops,
    }
    return Rig(parse_config(data)), key


def fly(rig: Rig) -> None:
    rig.persons(50.0)
    for d, x in (("d1", 8.0), ("d2", 20.0), ("d3", 30.0)):
        rig.pose(d, x)  # all in the main aisle (x 6-40 m, y 0-3 m, below 3 m)
        rig.cmd(d, 1.0)


def test_a_stop_binds_the_decisions_caps_and_log_until_released(tmp_path: Path) -> None:
    rig, key = stops_rig(tmp_path)
    fly(rig)
    rig.sup.step(tick=True)
    assert all(rig.limited(d)[-1]["binding"] != "stop" for d in ("d1", "d2", "d3"))
    rig.put(env.STOP_KEY, stop_payload(key, "s-d2", Scope(DRONE, "d2"), stamp_ns=T0))
    rig.out.clear()
    fly(rig)
    rig.sup.step(tick=True)
    (msg,) = rig.limited("d2")
    assert msg["binding"] == "stop" and msg["velocity_mps"] == [0.0, 0.0, 0.0]
    assert msg["reason"] == "stop s-d2 (hold drone d2, by alice): hold"
    caps = rig.caps("d2")[-1]
    assert caps["stop"] == "s-d2 (hold drone d2, by alice)" and caps["cap_mps"] == 0.0
    assert rig.limited("d1")[-1]["velocity_mps"] == [1.0, 0.0, 0.0]
    logged = [k for k, _ in rig.sink.inputs if k == "stop"]
    assert logged == ["stop"]
    # a release for another scope: still stopped; then the same scope
    rig.clock.advance(10 * MS)
    rig.put(env.RELEASE_KEY, release_payload(key, stamp_ns=rig.clock.now_ns()))
    rig.out.clear()
    fly(rig)
    rig.sup.step(tick=True)
    assert rig.limited("d2")[-1]["binding"] == "stop"
    rig.put(env.RELEASE_KEY, release_payload(key, Scope(DRONE, "d2"), stamp_ns=rig.clock.now_ns()))
    rig.out.clear()
    fly(rig)
    rig.sup.step(tick=True)
    assert rig.limited("d2")[-1]["binding"] != "stop"
    assert rig.sup.stops.status()["active"] == []


def test_a_zone_land_stop_from_the_policy_zone(tmp_path: Path) -> None:
    rig, key = stops_rig(tmp_path, land_speed_mps=0.5)
    aisle = Scope(ZONE, "main-aisle", ((6.0, 0.0), (40.0, 0.0), (40.0, 3.0), (6.0, 3.0)),
                  (0.0, 3.0))  # fmt: skip
    rig.put(env.STOP_KEY, stop_payload(key, "aisle", aisle, LAND, stamp_ns=T0))
    fly(rig)
    rig.pose("d3", 50.0)  # outside the aisle
    rig.sup.step(tick=True)
    for d in ("d1", "d2"):
        msg = rig.limited(d)[-1]
        assert msg["binding"] == "stop_land" and msg["velocity_mps"] == [0.0, 0.0, -0.5]
    assert rig.limited("d3")[-1]["binding"] != "stop_land"


def test_stop_records_go_to_the_sink_before_the_batch(tmp_path: Path) -> None:
    rig, key = stops_rig(tmp_path)
    got: list[object] = []
    rig.sink.on_input = lambda kind, k, t, v: got.append(v)  # type: ignore[method-assign]
    rig.put(env.STOP_KEY, stop_payload(key, "s1", stamp_ns=T0))
    rig.put(env.STOP_KEY, stop_payload(b"\x01" * 32, "forged", stamp_ns=T0))
    rig.sup.step(tick=True)
    records = [v for v in got if isinstance(v, StopRecord)]
    assert [(r.event, r.stop_id) for r in records] == [("stop", "s1"), ("refused", "")]
    assert records[1].refusal == "bad_mac" and records[1].message == "stop"
    assert STOP_TOPIC == "/fleetsafe/stops"


def test_a_supervisor_reads_back_latched_stops_from_other_holders(tmp_path: Path) -> None:
    rig, key = stops_rig(tmp_path)
    payload = stop_payload(key, "held", stamp_ns=T0)
    answer = json.dumps([payload.decode()]).encode()
    rig.bus.queryables["fleetsafe/stops/latched/shim-d1"] = lambda: answer
    rig.sup.stops.connect(rig.sup.transport, lambda: None)
    active = rig.sup.stops.status()["active"]
    assert isinstance(active, list) and [s["stop_id"] for s in active] == ["held"]
    assert json.loads(rig.sup.stops.latched()) == [payload.decode()]


def test_bad_stops_config_names_the_field(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"stops.interlocks\[0\].id: 'door' is not in"):
        parse_config({"stops": {"interlocks": [{"id": "door"}]}})
    with pytest.raises(ConfigError, match=r"stops.interlocks\[0\].target"):
        parse_config({"stops": {"operators": [{"id": "door", "key_file": "k"}],
                                "interlocks": [{"id": "door", "scope": "zone"}]}})  # fmt: skip
    with pytest.raises(ConfigError, match=r"stops\.land_speed_mps"):
        parse_config({"stops": {"land_speed_mps": 5.0}})
    write_key_file(tmp_path / "k", b"k" * 32)
    data = {"drones": [{"id": "d1", "key_file": str(tmp_path / "k")}],
            "stops": {"operators": [{"id": "a", "key_file": str(tmp_path / "k")}]}}  # fmt: skip
    with pytest.raises(ValueError, match="holds a drone key"):
        Rig(parse_config(data))


def test_the_console_s_zone_is_the_supervisor_s() -> None:
    """`fleetsafe stop --zone` sends the polygon and height band the supervisor's policy has."""
    import argparse

    from profiles import loading
    from supervisor.core.capmodel import CapModel
    from supervisor.service.stops import zone_scope
    from supervisor.stops.console import _zone

    regions = loading.load_body_regions()
    policy = loading.load_policy("warehouse-altitude", regions)
    model = CapModel([loading.load_airframe("cognifly-carbon")], regions, policy)
    for zone in ("packing-station", "main-aisle"):
        sent = _zone(argparse.Namespace(policy="warehouse-altitude", config=None, zone=zone))
        held = zone_scope(model, zone)
        assert sent == held and sent.polygon == held.polygon and sent.z_m == held.z_m
