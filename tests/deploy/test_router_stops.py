"""`fleetsafe acl` grants the stop keys to operator and interlock principals only: a real
router process with the generated ACL, real client sessions."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import zenoh

from supervisor.cli import main as cli
from supervisor.stops import envelope as env
from tests.deploy.loopback import client, free_port, start_router, wait_for
from tests.deploy.test_router_security import FLEET, Inbox, _flood

STOPS = """
[stops]
operators = [
  { id = "alice", key_file = "alice.key" },
  { id = "door", key_file = "door.key", release = false },
]
"""


def test_only_operators_stop_and_release_and_interlocks_only_stop(tmp_path: Path) -> None:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET + STOPS)
    creds, out = tmp_path / "creds", tmp_path / "acl.json5"
    argv = ["acl", str(fleet), "--observer", "ops", "-o", str(out), "--credentials-dir", str(creds)]
    assert cli(argv) == 0
    port = free_port()
    router = start_router(tmp_path, port, "--acl", str(out),
                          "--usrpwd-dictionary", str(creds / "usrpwd.dictionary"))  # fmt: skip
    endpoint = f"tcp/127.0.0.1:{port}"

    def as_(name: str) -> zenoh.Config:
        return client(endpoint, name, (creds / f"{name}.password").read_text().strip())

    stops, releases = Inbox(), Inbox()
    try:
        with contextlib.ExitStack() as stack:
            shim = stack.enter_context(zenoh.open(as_("drone-d1")))
            subs = [shim.declare_subscriber(env.STOP_KEY, stops),
                    shim.declare_subscriber(env.RELEASE_KEY, releases)]  # fmt: skip
            own = env.latched_key("shim-d1")
            q = shim.declare_queryable(own, lambda query: query.reply(own, b"[]"))
            alice = stack.enter_context(zenoh.open(as_("operator-alice")))
            assert wait_for(lambda: (alice.put(env.STOP_KEY, b"warm"), stops.count(b"warm"))[1] > 0,
                            5.0)  # fmt: skip
            _flood(alice, env.STOP_KEY, b"alice-stop")
            _flood(alice, env.RELEASE_KEY, b"alice-release")
            replies = list(alice.get(env.ALL_LATCHED, timeout=2.0))
            assert any(r.ok is not None for r in replies)
            with zenoh.open(as_("interlock-door")) as door:
                time.sleep(0.2)
                _flood(door, env.STOP_KEY, b"door-stop")
                _flood(door, env.RELEASE_KEY, b"door-release")  # may not release
            for name in ("drone-d2", "detector-cam-1", "observer-ops", "supervisor-sup-1"):
                with zenoh.open(as_(name)) as rogue:
                    time.sleep(0.2)
                    _flood(rogue, env.STOP_KEY, b"rogue")
                    _flood(rogue, env.RELEASE_KEY, b"rogue")
            q.undeclare()
            for s in subs:
                s.undeclare()
    finally:
        assert router.stop() == 0
    print(f"\nrouter ACL: rogue stops/releases delivered = "
          f"{stops.count(b'rogue') + releases.count(b'rogue')} of {8 * 50}; interlock releases "
          f"delivered = {releases.count(b'door-release')} of 50")  # fmt: skip
    assert stops.count(b"alice-stop") == 50 and releases.count(b"alice-release") == 50
    assert stops.count(b"door-stop") == 50 and releases.count(b"door-release") == 0
    assert stops.count(b"rogue") == 0 and releases.count(b"rogue") == 0
