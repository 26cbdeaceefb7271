"""Three supervisor shards behind a router; one is killed (-9) or frozen (SIGSTOP).

Figures printed: time to reassignment (kill to the first command a drone's shim accepts from
its new supervisor), the survivors' membership change after the kill, and the longest time any
drone went without an accepted command, against the shim's TTL.
"""

from __future__ import annotations

import signal
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh

from supervisor.deploy import rendezvous
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.rig import TTL_NS, DroneSide, start_shard, write_fleet

SIDS = ("sup-1", "sup-2", "sup-3")
DRONES = [f"d{i:02d}" for i in range(12)]
MS = 1_000_000
LEASE_MS = 1000


def _converged(side: DroneSide, replicas: int) -> bool:
    owners = side.owners_since(time.monotonic_ns() - 300 * MS)
    return all(len(o) == replicas for o in owners.values()) and len(
        set().union(*owners.values())
    ) == len(SIDS)


def _check_uncommanded(gaps_ms: dict[str, float], involved: list[str]) -> str:
    """The drones the failure involved must not wait past the TTL. A stall of this shared host
    (measured on the uninvolved drones, the control group, in the same window) is no failover
    delay: it is allowed for, plus 50 ms. Returns the figure line."""
    mine = max(gaps_ms[d] for d in involved)
    others = [gaps_ms[d] for d in gaps_ms if d not in involved]
    control = max(others) if others else 0.0
    bound = max(TTL_NS / MS, control + 50.0)
    assert mine < bound, (gaps_ms, involved)
    return f"involved drones {mine:.1f} ms, uninvolved (control) {control:.1f} ms"


def _fleet(tmp_path: Path, replicas: int) -> tuple[Proc, dict[str, Proc], str]:
    fleet = write_fleet(tmp_path, DRONES)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = start_router(tmp_path, port)
    extra = ("--lease-ms", str(LEASE_MS), "--replicas", str(replicas))
    shards = {sid: start_shard(tmp_path, fleet, sid, endpoint, *extra) for sid in SIDS}
    for p in shards.values():
        p.next_event("ready", 90.0)
    return router, shards, endpoint


def _stop_all(router: Proc, shards: dict[str, Proc]) -> None:
    for p in shards.values():
        p.stop()
    router.stop()


@pytest.mark.slow
def test_kill_9_one_of_three_supervisors(tmp_path):
    router, shards, endpoint = _fleet(tmp_path, replicas=1)
    try:
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, DRONES).start()
            try:
                assert wait_for(lambda: _converged(side, 1), 30.0), side.owners_since(0)
                time.sleep(0.5)
                recent = side.owners_since(time.monotonic_ns() - 250 * MS)
                owners = {d: o.pop() for d, o in recent.items() if o}
                victim = Counter(owners.values()).most_common(1)[0][0]
                moved = [d for d, o in owners.items() if o == victim]
                t_kill, wall_kill = time.monotonic_ns(), time.time_ns()
                shards[victim].signal(signal.SIGKILL)
                time.sleep(2.0)
                t_end = time.monotonic_ns()
            finally:
                side.close()
        survivors = [s for s in SIDS if s != victim]
        seen_ms = []
        for s in survivors:
            change = shards[s].next_event("change", 5.0)
            while victim in change["members"] or change["t_ns"] < wall_kill:
                change = shards[s].next_event("change", 5.0)
            seen_ms.append((change["t_ns"] - wall_kill) / MS)
        reassign_ms = []
        for d in moved:
            after = [t for t, s in side.accepted(d) if t > t_kill and s != victim]
            reassign_ms.append((after[0] - t_kill) / MS)
        raw_ms = max(side.max_gap_ns(d, t_kill - 500 * MS, t_end) / MS for d in DRONES)
        gaps_ms = {d: side.uncommanded_ns(d, t_kill - 500 * MS, t_end) / MS for d in DRONES}
        final = side.owners_since(t_end - 800 * MS)
    finally:
        _stop_all(router, shards)
    print(
        f"\nkill -9 {victim} ({len(moved)} of {len(DRONES)} drones): survivors saw it after "
        f"{max(seen_ms):.1f} ms; time to reassignment max {max(reassign_ms):.1f} ms; "
        f"time uncommanded max: {_check_uncommanded(gaps_ms, moved)} (TTL {TTL_NS / MS:.0f} "
        f"ms; longest gap between accepted commands {raw_ms:.1f} ms)"
    )
    # a host stall delays every drone alike: the drones not moved (the control group, same
    # window) measure it, as in _check_uncommanded
    control_ms = max(
        side.max_gap_ns(d, t_kill - 500 * MS, t_end) / MS for d in DRONES if d not in moved
    )
    assert max(reassign_ms) < max(TTL_NS / MS, control_ms + 50.0), (reassign_ms, control_ms)
    for d in DRONES:  # each drone now served by exactly its rendezvous owner among survivors
        assert final[d] == {rendezvous.owners(survivors, d)[0]}, (d, final[d])


@pytest.mark.slow
def test_frozen_supervisor_is_covered_by_its_replica(tmp_path):
    """SIGSTOP: nothing closes the TCP link, so only the lease reveals it; with two replicas per
    drone the other supervisor keeps commanding meanwhile, and no drone waits past the TTL."""
    router, shards, endpoint = _fleet(tmp_path, replicas=2)
    try:
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, DRONES).start()
            try:
                assert wait_for(lambda: _converged(side, 2), 30.0), side.owners_since(0)
                time.sleep(0.5)
                victim = SIDS[0]
                # the victim's drones by the assignment itself: which of them it happened to
                # command in the last moments depends on the host's scheduling (once, 18 Dec,
                # under a loaded suite, none in 250 ms)
                involved = [d for d in DRONES if victim in rendezvous.owners(list(SIDS), d, 2)]
                t_stop, wall_stop = time.monotonic_ns(), time.time_ns()
                shards[victim].signal(signal.SIGSTOP)
                change = shards[SIDS[1]].next_event("change", 2 * LEASE_MS / 1000 + 2)
                while victim in change["members"] or change["t_ns"] < wall_stop:
                    change = shards[SIDS[1]].next_event("change", 3.0)
                time.sleep(1.0)
                t_end = time.monotonic_ns()
            finally:
                side.close()
        raw_ms = max(side.max_gap_ns(d, t_stop - 500 * MS, t_end) / MS for d in DRONES)
        gaps_ms = {d: side.uncommanded_ns(d, t_stop - 500 * MS, t_end) / MS for d in DRONES}
        final = side.owners_since(t_end - 500 * MS)
    finally:
        _stop_all(router, shards)
    detect_ms = (change["t_ns"] - wall_stop) / MS
    print(
        f"\nSIGSTOP {victim}, lease {LEASE_MS} ms: declared dead after {detect_ms:.0f} ms; "
        f"with 2 replicas, time uncommanded max: {_check_uncommanded(gaps_ms, involved)} "
        f"(TTL {TTL_NS / MS:.0f} ms; longest gap between accepted commands {raw_ms:.1f} ms)"
    )
    assert detect_ms < 1.5 * LEASE_MS
    survivors = [s for s in SIDS if s != victim]
    for d in DRONES:
        assert final[d] == set(rendezvous.owners(survivors, d, 2)), (d, final[d])
