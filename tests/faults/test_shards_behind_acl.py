"""Shards behind the access-controlled router: they see each other's liveliness tokens, split
the fleet, and each drone gets its limited commands from its one shard (user/password ACL)."""

from __future__ import annotations

import json
import time

import pytest
import zenoh

from supervisor.cli import main as cli
from supervisor.deploy import rendezvous
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.rig import DroneSide, start_shard, write_fleet

SIDS = ("sup-1", "sup-2")
DRONES = ["d1", "d2", "d3", "d4"]
MS = 1_000_000


def _members(p: Proc, timeout_s: float) -> list[str]:
    """The shard's membership once it lists every shard (events may precede `ready`)."""
    events = [json.loads(line) for line in p.history if line.startswith("{")]
    members = [e["members"] for e in events if e["event"] in ("ready", "change")]
    deadline = time.monotonic() + timeout_s
    while not members or members[-1] != list(SIDS):
        members.append(p.next_event("change", max(0.0, deadline - time.monotonic()))["members"])
    return list(members[-1])


@pytest.mark.slow
def test_shards_split_the_fleet_through_the_acl(tmp_path):
    fleet = write_fleet(tmp_path, DRONES)
    creds = tmp_path / "creds"
    argv = ["acl", str(fleet), *(a for s in SIDS for a in ("--supervisor", s))]
    assert cli([*argv, "-o", str(tmp_path / "acl.json5"), "--credentials-dir", str(creds)]) == 0
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    start_router(
        tmp_path,
        port,
        "--acl",
        str(tmp_path / "acl.json5"),
        "--usrpwd-dictionary",
        str(creds / "usrpwd.dictionary"),
    )
    shards = {
        s: start_shard(tmp_path, fleet, s, endpoint, "--user", f"supervisor-{s}",
                       "--password-file", str(creds / f"supervisor-{s}.password"))
        for s in SIDS
    }  # fmt: skip
    for p in shards.values():
        p.next_event("ready", 90.0)
    for s, p in shards.items():  # each sees the other (liveliness through the ACL)
        assert _members(p, 20.0) == list(SIDS), s
    # one session per drone identity: the ACL lets a drone hear only its own commands
    sessions = [
        zenoh.open(client(endpoint, f"drone-{d}", (creds / f"drone-{d}.password").read_text()
                          .strip()))
        for d in DRONES
    ]  # fmt: skip
    try:
        sides = [DroneSide(s, tmp_path, [d], detector=False).start()
                 for s, d in zip(sessions, DRONES, strict=True)]  # fmt: skip
        try:
            assert wait_for(lambda: all(len(x.accepted(x.drones[0])) > 20 for x in sides), 20.0)
            time.sleep(0.5)
            owners = {x.drones[0]: x.owners_since(time.monotonic_ns() - 300 * MS)[x.drones[0]]
                      for x in sides}  # fmt: skip
        finally:
            for x in sides:
                x.close()
    finally:
        for s in sessions:
            s.close()
    print(f"\nshards behind the ACL: {owners}")
    for d in DRONES:
        assert owners[d] == {rendezvous.owners(list(SIDS), d)[0]}, (d, owners[d])
