"""A rogue publishing limited commands for drone d1: dropped by the router's ACL, and, when it
bypasses the router (reaching the drone's own listener directly), refused by the shim.

Five attacks, `PER_KIND` each: forged (MAC under another key), unsealed (no MAC), tampered (a
captured command with its velocity changed), replayed (captured commands re-sent verbatim) and
garbage. The drone's side runs the shim's `Watchdog` with d1's real key.
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh

from supervisor.shim import envelope as env
from supervisor.wire import keys
from tests.deploy.loopback import client, free_port, start_router, wait_for, write_acl
from tests.faults.rig import DroneSide, start_shard, write_fleet

PER_KIND = 200
ROGUE_VX = 7.7


def _attacks(captured: list[bytes]) -> list[bytes]:
    now = time.time_ns()
    out = []
    for i in range(PER_KIND):
        fields = {
            "drone_id": "d1",
            "supervisor_id": "rogue",
            "seq": 10**9 + i,
            "stamp_ns": now,
            "cmd_stamp_ns": now,
            "velocity_mps": [ROGUE_VX, 0.0, 0.0],
            "yaw_rate_rps": 0.0,
            "cap_mps": 9.0,
            "binding": "platform",
            "reason": "rogue",
        }
        out.append(env.seal(fields, os.urandom(32)))  # forged
        out.append(json.dumps(fields).encode())  # unsealed
        legit = json.loads(captured[i % len(captured)])
        legit["velocity_mps"] = [ROGUE_VX, 0.0, 0.0]
        out.append(json.dumps(legit).encode())  # tampered, MAC kept
        out.append(captured[i % len(captured)])  # replayed
        out.append(os.urandom(1 + i % 300))  # garbage
    return out


def _rogue_accepted(side: DroneSide) -> int:
    with side.lock:
        cmds = list(side.logs["d1"].accepted_commands)
    seqs = Counter((c.supervisor_id, c.seq) for c in cmds)
    replays = sum(n - 1 for n in seqs.values())
    forged = sum(c.supervisor_id != "sup-1" or c.velocity_mps[0] == ROGUE_VX for c in cmds)
    return replays + forged


def _flood(session: zenoh.Session, payloads: list[bytes]) -> None:
    pub = session.declare_publisher(keys.cmd_vel_limited("d1"))
    for i, p in enumerate(payloads):
        pub.put(p)
        if i % 100 == 99:
            time.sleep(0.01)  # a sustained attack, not one burst the queues would drop
    time.sleep(0.5)
    pub.undeclare()


@pytest.mark.slow
def test_rogue_limited_commands_are_dropped_by_the_router_and_refused_by_the_shim(
    tmp_path: Path,
):
    fleet = write_fleet(tmp_path, ["d1", "d2"])
    creds = tmp_path / "creds"
    write_acl(tmp_path, fleet, "--supervisor", "sup-1", creds=creds)
    port, drone_port = free_port(), free_port()
    router_ep = f"tcp/127.0.0.1:{port}"
    router = start_router(
        tmp_path,
        port,
        "--acl",
        str(tmp_path / "acl.json5"),
        "--usrpwd-dictionary",
        str(creds / "usrpwd.dictionary"),
    )
    shard = start_shard(
        tmp_path,
        fleet,
        "sup-1",
        router_ep,
        "--user",
        "supervisor-sup-1",
        "--password-file",
        str(creds / "supervisor-sup-1.password"),
    )

    def pw(name: str) -> str:
        return (creds / f"{name}.password").read_text().strip()

    # the drone's shim also listens on a second path that bypasses the router (a misconfigured
    # companion computer, or an attacker on the drone's own network segment)
    bypass_conf = zenoh.Config()
    bypass_conf.insert_json5("scouting/multicast/enabled", "false")
    bypass_conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{drone_port}"]))
    try:
        shard.next_event("ready", 90.0)
        with (
            zenoh.open(client(router_ep, "drone-d1", pw("drone-d1"))) as drone,
            zenoh.open(bypass_conf) as bypass,
        ):
            side = DroneSide(drone, tmp_path, ["d1"], detector=False, also_listen=[bypass])
            side.start()
            try:
                assert wait_for(lambda: len(side.accepted("d1")) > 20, 20.0)
                with side.lock:
                    captured = list(side.logs["d1"].raw[-20:])
                attacks = _attacks(captured)
                # through the router, authenticated as another drone and as a detector
                with side.lock:
                    raw_before = len(side.logs["d1"].raw)
                    refused_before = side.logs["d1"].refused
                for name in ("drone-d2", "detector-cam-1"):
                    with zenoh.open(client(router_ep, name, pw(name))) as rogue:
                        time.sleep(0.2)
                        _flood(rogue, attacks)
                with side.lock:
                    delivered_via_router = side.logs["d1"].refused - refused_before
                    attack_set = set(attacks)
                    rogue_seen = sum(p in attack_set for p in side.logs["d1"].raw[raw_before:])
                accepted_via_router = _rogue_accepted(side)
                # bypassing the router: straight to the drone's listener
                direct = client(f"tcp/127.0.0.1:{drone_port}")
                with zenoh.open(direct) as rogue:
                    time.sleep(0.3)
                    _flood(rogue, attacks)
                with side.lock:
                    refused_direct = side.logs["d1"].refused - refused_before - delivered_via_router
                    reasons = dict(side.logs["d1"].watchdog.status()["refusals"])  # type: ignore[call-overload]
                accepted_total = _rogue_accepted(side)
                still_served = len(side.accepted("d1"))
            finally:
                side.close()
    finally:
        shard.stop()
        router.stop()
    sent = 2 * len(attacks)
    print(
        f"\nrogue: via router {sent} sent, {rogue_seen} delivered ({delivered_via_router} "
        f"refused), "
        f"{accepted_via_router} accepted; bypassing the router {len(attacks)} sent, "
        f"{refused_direct} refused by the shim {reasons}; rogue commands accepted = "
        f"{accepted_total}"
    )
    assert rogue_seen == 0  # not one of the attack payloads reached the drone via the router
    assert delivered_via_router == 0
    assert accepted_total == 0
    assert refused_direct >= 0.9 * len(attacks)  # delivered directly, and refused
    assert {"bad_mac", "missing_mac", "malformed"} <= set(reasons)
    assert still_served > 20
