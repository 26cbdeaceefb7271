"""ShardMembership with a manual clock: joins, leaves, handoff overlap, thread safety."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from supervisor.core.clock import ManualClock
from supervisor.deploy import rendezvous
from supervisor.deploy.membership import ShardMembership, supervisor_of

DRONES = [f"d{i}" for i in range(60)]
MS = 1_000_000


def test_alone_it_serves_everything_and_splits_when_others_join():
    clock = ManualClock(1_000 * MS)
    m = ShardMembership("s1", DRONES, clock, handoff_s=0.1)
    assert m.served_mask(clock.now_ns()).all()
    m.joined("s2")
    m.joined("s3")
    mine = rendezvous.shard(["s1", "s2", "s3"], DRONES, "s1")
    assert m.owned_ids() == mine
    assert m.members() == ("s1", "s2", "s3")
    assert m.version == 2
    # drones lost to the newcomers are still served during the handoff, then not
    assert m.served_mask(clock.now_ns() + 99 * MS).all()
    after = m.served_mask(clock.now_ns() + 101 * MS)
    assert {d for d, s in zip(DRONES, after, strict=True) if s} == mine
    assert not after.flags.writeable


def test_a_dead_member_s_drones_are_taken_at_once():
    clock = ManualClock(0)
    m = ShardMembership("s1", DRONES, clock, handoff_s=0.0)
    for s in ("s2", "s3"):
        m.joined(s, now_ns=0)
    before = m.owned_ids()
    clock.set(5 * MS)
    m.left("s2")
    change = m.changes[-1]
    assert change.stamp_ns == 5 * MS and change.members == ("s1", "s3")
    gained = set(change.gained)
    assert gained and not change.lost
    assert m.owned_ids() == before | gained
    assert all(m.serves(d, 5 * MS) for d in gained)
    assert gained == rendezvous.shard(["s1", "s3"], DRONES, "s1") - before


def test_duplicates_self_and_unknown_are_ignored():
    m = ShardMembership("s1", DRONES, ManualClock(0))
    m.joined("s1")
    m.left("s1")
    m.left("nobody")
    m.joined("s2")
    m.joined("s2")
    assert m.version == 1
    assert not m.serves("not-a-drone", 0)
    assert supervisor_of("fleetsafe/supervisor/s9/alive") == "s9"
    assert supervisor_of("fleetsafe/supervisor/s9/status") is None
    assert supervisor_of("other/supervisor/s9/alive") is None
    with pytest.raises(ValueError):
        ShardMembership("s1", DRONES, ManualClock(0), handoff_s=-1.0)


def test_concurrent_events_and_reads_end_consistent():
    clock = ManualClock(0)
    m = ShardMembership("s1", DRONES, clock, replicas=2, handoff_s=0.0)
    others = [f"s{i}" for i in range(2, 8)]
    stop = threading.Event()
    bad: list[int] = []

    def reader() -> None:
        while not stop.is_set():
            mask = m.served_mask(0)
            if mask.shape != (len(DRONES),):
                bad.append(mask.shape[0])

    t = threading.Thread(target=reader)
    t.start()
    for _ in range(20):
        for s in others:
            m.joined(s)
        for s in others[:3]:
            m.left(s)
    stop.set()
    t.join(5)
    assert not bad
    expected = rendezvous.shard(["s1", *others[3:]], DRONES, "s1", 2)
    assert m.owned_ids() == expected
    np.testing.assert_array_equal(m.served_mask(0), [d in expected for d in DRONES])
