"""The logs of a supervisor shard killed with SIGKILL: recovered, audited as part of the fleet
record, and the records lost counted against what the drones actually received."""

from __future__ import annotations

import json
import signal
import time
from collections import Counter

import pytest
import zenoh

from supervisor.deploy.fleet_audit import fleet_audit
from supervisor.deploy.fleet_audit import main as fleet_audit_main
from tests.deploy.loopback import client, free_port, start_router, wait_for
from tests.faults.rig import DroneSide, start_shard, write_fleet

SIDS = ("sup-1", "sup-2", "sup-3")
DRONES = [f"d{i:02d}" for i in range(9)]
MS = 1_000_000
# What a SIGKILL may lose of a shard's record: the recorder's flush interval (0.5 s) plus its
# poll, with slack for a shard whose decision loop and zenoh threads share the GIL with the
# writer on a loaded 2-core machine (tests/recording/test_sigkill.py bounds the recorder alone
# at 0.9 s).
LOSS_BOUND_NS = 1_000_000_000


@pytest.mark.slow
def test_killed_shard_log_is_recovered_and_its_losses_counted(tmp_path):
    fleet = write_fleet(tmp_path, DRONES)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    logs = tmp_path / "logs"
    router = start_router(tmp_path, port)
    shards = {s: start_shard(tmp_path, fleet, s, endpoint, "--record", str(logs)) for s in SIDS}
    try:
        for p in shards.values():
            p.next_event("ready", 90.0)
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, DRONES).start()
            try:

                def converged() -> bool:
                    owners = side.owners_since(time.monotonic_ns() - 300 * MS)
                    return all(len(o) == 1 for o in owners.values())

                assert wait_for(converged, 30.0)
                time.sleep(2.0)
                recent = side.owners_since(time.monotonic_ns() - 250 * MS)
                victim = Counter(o.pop() for o in recent.values() if o).most_common(1)[0][0]
                wall_kill = time.time_ns()
                shards[victim].signal(signal.SIGKILL)
                time.sleep(1.5)
            finally:
                side.close()
    finally:
        for p in shards.values():
            p.stop()
        router.stop()
    report = fleet_audit([logs])
    # a truncated shard log and a handoff gap are warnings, not failures: exit code 0
    assert fleet_audit_main([str(logs), "--json", str(tmp_path / "fleet.json")]) == 0
    assert json.loads((tmp_path / "fleet.json").read_text())["verdict"] == report["verdict"]
    by_sid = {s["supervisor_id"]: s for s in report["shards"]}
    killed = by_sid[victim]
    with side.lock:
        received = [
            c
            for log in side.logs.values()
            for c in log.accepted_commands
            if c.supervisor_id == victim
        ]
    last = killed["last_decision_ns"]
    lost = sum(c.stamp_ns > last for c in received)
    # the records the drones accepted from it in the bound's span before the kill
    allowed = sum(wall_kill - LOSS_BOUND_NS < c.stamp_ns <= wall_kill for c in received)
    time_lost_ms = (wall_kill - last) / MS
    worst_gap = max(d["max_gap_ms"] for d in report["drones"].values())
    print(
        f"\nkilled {victim}: log {'complete' if killed['complete'] else 'truncated'}, "
        f"{killed['unreadable_bytes']} bytes unreadable, {killed['decisions']} decisions "
        f"recovered, audit {killed['verdict']}; records lost = {lost} of {len(received)} "
        f"commands the drones accepted from it (last {time_lost_ms:.0f} ms before the kill); "
        f"fleet record {report['verdict']}, longest per-drone gap {worst_gap:.0f} ms; "
        f"reasons: {report['reasons']}"
    )
    assert set(by_sid) == set(SIDS)  # every shard's session is in the fleet record
    assert killed["decisions"] > 0 and not killed["complete"]
    assert all(by_sid[s]["complete"] for s in SIDS if s != victim)
    # the loss bound, in time and in records: what is missing from its log is what it sent in
    # at most its last second before the kill
    assert 0 <= time_lost_ms < LOSS_BOUND_NS / MS
    assert 0 <= lost <= allowed and len(received) > lost
    assert all(d["decisions"] > 0 for d in report["drones"].values())
    # audited: WARN, for its truncation (and gaps), never FAIL (its chain verified up to the last
    # checkpoint, every recovered decision reproduced); the fleet record WARN; no output over cap
    victim_reasons = [r for r in report["reasons"] if r.startswith(f"{victim}: ")]
    assert killed["verdict"] == "WARN", victim_reasons
    assert any("cut at byte" in r for r in victim_reasons), victim_reasons
    assert report["verdict"] == "WARN", report["reasons"]
    assert not [r for r in report["reasons"] if "over cap" in r], report["reasons"]
