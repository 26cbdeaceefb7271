"""A supervisor started before it can reach the shims still reads their latched stops back:
it asks again for its first seconds. Two real zenoh peers on loopback: the supervisor's
`ServiceStops` on one, and on the other, connected only after the supervisor's first query, a
holder answering with the signed stop it still holds (as a shim does)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import zenoh

from supervisor.service.config import ZenohConfig, parse_config
from supervisor.service.setup import load_model
from supervisor.service.stops import ServiceStops
from supervisor.service.zenoh_transport import ZenohTransport
from supervisor.shim.keys import write_key_file
from supervisor.stops import envelope as env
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
