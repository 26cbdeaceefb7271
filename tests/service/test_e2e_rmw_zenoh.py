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
import xxhash

from supervisor.service.config import parse_config
from supervisor.service.process import SupervisorProcess, free_port

TALKER = Path(__file__).with_name("rmw_talker.py")
COMMANDS = 20
TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
ODOM_HASH = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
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
    # Every reply is the command limited (its yaw rate kept) or an all-zero Twist: the zero the
    # service sends while the drone's command is stale (its pose can arrive, and be decided on
    # a watchdog tick, before its first command) or its pose is (a loaded host delays it).
    moving = [m["twist"] for m in result["limited"] if any(m["twist"])]
    zeros = len(result["limited"]) - len(moving)
    print(f"\n{len(moving)} limited replies, {zeros} zero replies, {result['sent']} commands sent")
    assert len(moving) >= COMMANDS
    assert all(t[5] == 0.3 for t in moving), moving  # the yaw rate passes unchanged
    assert zeros <= result["sent"] - COMMANDS + 1, result  # at most one zero per extra command
    status = supervisor.status()
    assert status["rejected"]["total"] == 0, status  # attachments and CDR all accepted
    assert status["accepted"]["cmd_vel"] >= COMMANDS and status["accepted"]["pose"] >= COMMANDS


def test_ros_graph_shows_fleetsafe_with_the_gid_of_its_samples(
    supervisor: SupervisorProcess,
) -> None:
    """The tokens `ros2 node list` / `ros2 topic info -v` read (note §1.5), and the GID they
    imply (XXH3-128 of the token, low 64 bits LE then high) equals the attachments' GID."""
    result = talk(supervisor.endpoint, "--ns", "drone1", "--commands", "3")
    mine = [t for t in result["tokens"] if "/fleetsafe_rmw_e2e" in t]
    zid = mine[0].split("/")[2]
    assert zid != result["zid"] and len(zid) >= 16
    lv = f"@ros2_lv/0/{zid}/0"
    twist = "geometry_msgs::msg::dds_::Twist_/" + TWIST_HASH
    limited = f"{lv}/3/MP/%/%/fleetsafe_rmw_e2e/%drone1%cmd_vel_limited/{twist}/::,1:,:,:,,"
    assert sorted(mine) == sorted(
        [
            f"{lv}/0/NN/%/%/fleetsafe_rmw_e2e",
            f"{lv}/1/MS/%/%/fleetsafe_rmw_e2e/%drone1%odom/"
            f"nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}/2::,1:,:,:,,",
            f"{lv}/2/MS/%/%/fleetsafe_rmw_e2e/%drone1%cmd_vel/{twist}/2::,1:,:,:,,",
            limited,
            # the Humble drone, also in domain 0: entity ids 7, 8, 9
            f"{lv}/7/MS/%/%/fleetsafe_rmw_e2e/%fleet%h1%odom/"
            "nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported/2::,1:,:,:,,",
            f"{lv}/8/MS/%/%/fleetsafe_rmw_e2e/%fleet%h1%cmd_vel/"
            "geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported/2::,1:,:,:,,",
            f"{lv}/9/MP/%/%/fleetsafe_rmw_e2e/%fleet%h1%cmd_vel_limited/"
            "geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported/::,1:,:,:,,",
        ]
    )
    digest = xxhash.xxh3_128_digest(limited.encode())
    gid = digest[8:][::-1] + digest[:8][::-1]
    assert {bytes.fromhex(m["attachment"])[17:] for m in result["limited"]} == {gid}
    domain7 = talk(supervisor.endpoint, "--domain", "7", "--commands", "1")["tokens"]
    assert f"@ros2_lv/7/{zid}/0/0/NN/%/%/fleetsafe_rmw_e2e" in domain7
    assert any(f"/{zid}/0/6/MP/" in t and "%drone1%cmd_vel_limited" in t for t in domain7)


def test_other_domain_and_humble_keys(supervisor: SupervisorProcess) -> None:
    r2 = talk(supervisor.endpoint, "--ns", "drone1", "--domain", "7", "--commands", "5")
    check_limited(r2, 5)
    h1 = talk(supervisor.endpoint, "--ns", "fleet/h1", "--humble", "--commands", "5")
    check_limited(h1, 5)


def test_unconfigured_namespace_gets_nothing(supervisor: SupervisorProcess) -> None:
    result = talk(supervisor.endpoint, "--ns", "drone9", "--commands", "3", "--timeout", "1.5")
    assert result["sent"] >= 3 and result["limited"] == []  # nothing back, however many sent
