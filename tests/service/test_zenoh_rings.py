"""ZenohTransport's ring subscriptions, on two real sessions on loopback: a pass delivers the
newest sample per key, in arrival order, and counts the rest as superseded."""

from __future__ import annotations

import time
from collections.abc import Callable

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.process import client_config, free_port
from supervisor.service.zenoh_transport import ZenohTransport
from supervisor.zenoh_session import open_session

SENT = [("a", 1), ("b", 1), ("a", 2), ("c", 1), ("a", 3), ("b", 2)]


def _wait(pred: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_a_pass_delivers_the_newest_sample_per_key_and_counts_the_rest() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    transport = ZenohTransport(ZenohConfig(listen=(endpoint,)))
    got: list[tuple[str, bytes]] = []
    poses: list[tuple[str, bytes]] = []
    passes: list[list[tuple[str, bytes]]] = []
    try:
        transport.subscribe("t/*/cmd", lambda k, p: got.append((k, p)), ring=64)
        transport.subscribe("t/*/pose", lambda k, p: poses.append((k, p)), ring=64)
        with open_session(client_config(endpoint)) as client:

            def probe() -> bool:  # the route is up once a probe comes through a poll
                client.put("t/probe/cmd", b"probe")
                time.sleep(0.05)
                transport.poll()
                return ("t/probe/cmd", b"probe") in got

            assert _wait(probe)
            time.sleep(0.1)
            transport.poll()  # probes still on their way
            got.clear()
            before = transport.superseded
            for key, n in SENT:  # one link: they arrive in this order
                client.put(f"t/{key}/cmd", f"{key}{n}".encode())
            client.put("t/x/pose", b"x1")
            client.put("t/y/pose", b"y1")
            client.put("t/end/cmd", b"end")
            time.sleep(0.3)  # loopback delivers in far less: then everything is in one pass

            def drained() -> bool:
                start = len(got)
                transport.poll()
                passes.append(got[start:])
                return ("t/end/cmd", b"end") in got

            assert _wait(drained)
        after = transport.superseded
    finally:
        transport.close()
    superseded = after["t/*/cmd"] - before["t/*/cmd"]
    assert after["t/*/pose"] == before["t/*/pose"]
    assert poses == [("t/x/pose", b"x1"), ("t/y/pose", b"y1")]
    # whatever the passes: nothing lost (delivered + superseded = sent), no key twice in a
    # pass, and each key's last delivered sample is its newest
    assert len(got) + superseded == len(SENT) + 1
    for p in passes:
        assert len({k for k, _ in p}) == len(p)
    last = {k: v for k, v in got}
    assert last == {"t/a/cmd": b"a3", "t/b/cmd": b"b2", "t/c/cmd": b"c1", "t/end/cmd": b"end"}
    if len([p for p in passes if p]) == 1:  # as on any box not starved for 0.3 s: exactly
        assert got == [("t/c/cmd", b"c1"), ("t/a/cmd", b"a3"), ("t/b/cmd", b"b2"),
                       ("t/end/cmd", b"end")]  # fmt: skip
        assert superseded == 3


def test_the_supervisor_counts_ring_superseded_inputs_as_received_and_superseded() -> None:
    """Status's accounting stays whole: what the rings' drain superseded counts in `received`
    and `inbox_superseded`, as when the inbox superseded it (tests/faults/test_fuzz_inputs.py
    checks the same under a flood)."""
    from supervisor.core.clock import SystemClock
    from supervisor.service.bench import fleet_config
    from supervisor.service.supervisor import Supervisor
    from supervisor.wire import keys

    config = fleet_config(2, free_port())
    transport = ZenohTransport(config.zenoh)
    sup = Supervisor(config, transport, SystemClock())
    sup.connect()
    try:
        with open_session(client_config(config.zenoh.listen[0])) as client:
            pub = client.declare_publisher(keys.cmd_vel("b0"))
            assert _wait(lambda: _one_received(sup, pub))
            time.sleep(0.1)
            transport.poll()
            sup.inbox.drain()  # nothing pending: what follows is counted from here
            status0 = _status(sup)
            for n in range(5):
                client.put(keys.cmd_vel("b0"), b'{"stamp_ns":%d,"velocity_mps":[0,0,0]}' % n)
            time.sleep(0.3)

            def all_received() -> bool:
                transport.poll()
                return _status(sup)["received"]["cmd_vel"] - status0["received"]["cmd_vel"] == 5

            assert _wait(all_received)
            status1 = _status(sup)
            pending = sup.inbox.drain()
            ring = transport.superseded[keys.ALL_COMMANDS]
    finally:
        sup.stop()
        transport.close()
    superseded = status1["loop"]["inbox_superseded"] - status0["loop"]["inbox_superseded"]
    # five received, the newest pending, the other four superseded (in the ring's pass, or
    # in the inbox when the passes split them), never decoded
    assert superseded == 4
    assert [p[2] for p in pending] == [b'{"stamp_ns":4,"velocity_mps":[0,0,0]}']
    assert ring >= 1  # on a box not starved for 0.3 s, the ring's pass took all four


def _one_received(sup: object, pub: zenoh.Publisher) -> bool:
    pub.put(b"{}")
    time.sleep(0.05)
    sup.transport.poll()  # type: ignore[attr-defined]
    return bool(sup.inbox.received["cmd_vel"])  # type: ignore[attr-defined]


def _status(sup: object) -> dict:  # type: ignore[type-arg]
    import json

    return dict(json.loads(sup.status()))  # type: ignore[attr-defined]
