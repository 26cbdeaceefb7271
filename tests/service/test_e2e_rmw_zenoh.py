"""End to end without a bridge: `fleetsafe run` in a subprocess, and in another a plain-zenoh
stand-in for an rmw_zenoh node (rmw_talker.py, which imports nothing of fleetsafe)."""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from supervisor.service.config import parse_config
from supervisor.service.process import SupervisorProcess, free_port

TALKER = Path(__file__).with_name("rmw_talker.py")
COMMANDS = 20
VX_MPS = 8.0


def talk(endpoint: str, *args: str) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, str(TALKER), "--connect", endpoint, *args],
        capture_output=True,
        timeout=60,
        check=True,
    )
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def drone(id_: str, ns: str, **over: object) -> dict[str, object]:
    return {"id": id_, "codec": "rmw_zenoh", "ros_namespace": ns, **over}


@pytest.fixture(scope="module")
def supervisor() -> Any:
    port = free_port()
    config = parse_config(
        {
            "supervisor_id": "rmw-e2e",
            "drones": [
                {"id": "j1"},
                drone("r1", "drone1"),
                drone("r2", "drone1", ros_domain_id=7),  # same namespace, other domain
                drone("h1", "fleet/h1", ros_distro="humble"),
            ],
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        }
    )
    with SupervisorProcess(config) as sp:
        sp.open_client().close()  # until it answers its status queryable
        yield sp
        assert sp.stop() == 0, sp.log()


def check_limited(result: dict[str, Any], expect_min: int) -> None:
    """Limited Twists: CDR LE, no faster than commanded, attachments well formed."""
    got = result["limited"]
    assert len(got) >= expect_min, result
    seqs, gids = [], set()
    now_ns = time.time_ns()
    for m in got:
        assert m["header"] == "00010000"
        lin, ang = m["twist"][:3], m["twist"][3:]
        assert math.hypot(*lin) < VX_MPS  # no detection source: the force cap binds
        assert lin[1] == 0.0 and lin[2] == 0.0 and ang[:2] == [0.0, 0.0]
        att = bytes.fromhex(m["attachment"])
        assert len(att) == 33 and att[16] == 0x10
        seq, stamp_ns = struct.unpack_from("<qq", att)
        assert abs(now_ns - stamp_ns) < 60e9  # epoch ns, not a boot clock
        seqs.append(seq)
        gids.add(att[17:])
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # strictly increasing by 1
    assert len(gids) == 1  # one publisher, one GID


def test_rmw_node_gets_limited_twists(supervisor: SupervisorProcess) -> None:
    result = talk(supervisor.endpoint, "--ns", "drone1", "--commands", str(COMMANDS))
    check_limited(result, COMMANDS)
    assert [m["twist"][5] for m in result["limited"][:COMMANDS]] == [0.3] * COMMANDS  # yaw rate
    status = supervisor.status()
    assert status["rejected"]["total"] == 0, status  # attachments and CDR all accepted
    assert status["accepted"]["cmd_vel"] >= COMMANDS and status["accepted"]["pose"] >= COMMANDS


def test_other_domain_and_humble_keys(supervisor: SupervisorProcess) -> None:
    r2 = talk(supervisor.endpoint, "--ns", "drone1", "--domain", "7", "--commands", "5")
    check_limited(r2, 5)
    h1 = talk(supervisor.endpoint, "--ns", "fleet/h1", "--humble", "--commands", "5")
    check_limited(h1, 5)


def test_unconfigured_namespace_gets_nothing(supervisor: SupervisorProcess) -> None:
    result = talk(supervisor.endpoint, "--ns", "drone9", "--commands", "3", "--timeout", "1.5")
    assert result["sent"] == 3 and result["limited"] == []
