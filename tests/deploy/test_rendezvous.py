"""Rendezvous assignment: deterministic, minimal movement, balanced, replicas distinct."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.deploy import rendezvous

ids = st.from_regex(r"[a-z0-9\-]{1,12}", fullmatch=True)
members_st = st.lists(ids, min_size=2, max_size=6, unique=True)
drones_st = st.lists(ids, min_size=1, max_size=60, unique=True)


@settings(max_examples=150, deadline=None)
@given(members_st, drones_st, st.integers(1, 2))
def test_a_leaving_member_moves_only_its_drones(members, drones, replicas):
    before = rendezvous.assign(members, drones, replicas)
    gone = members[0]
    after = rendezvous.assign(members[1:], drones, replicas)
    for d in drones:
        if gone not in before[d]:
            assert after[d] == before[d]  # untouched
        else:
            kept = tuple(m for m in before[d] if m != gone)
            assert after[d][: len(kept)] == kept  # survivors keep it, one successor added
            assert gone not in after[d]


@settings(max_examples=150, deadline=None)
@given(members_st, drones_st, ids)
def test_a_joining_member_takes_drones_only_for_itself(members, drones, new):
    if new in members:
        return
    before = rendezvous.assign(members, drones)
    after = rendezvous.assign([*members, new], drones)
    for d in drones:
        assert after[d] == before[d] or after[d] == (new,)


@settings(max_examples=100, deadline=None)
@given(members_st, drones_st, st.integers(1, 3))
def test_same_answer_in_any_order_and_replicas_distinct(members, drones, replicas):
    a = rendezvous.assign(members, drones, replicas)
    b = rendezvous.assign(list(reversed(members)), list(reversed(drones)), replicas)
    assert a == b
    for owners in a.values():
        assert len(owners) == min(replicas, len(members)) == len(set(owners))


def test_shard_is_the_members_part_of_the_assignment():
    members, drones = ["s1", "s2", "s3"], [f"d{i}" for i in range(300)]
    full = rendezvous.assign(members, drones, 2)
    for m in members:
        assert rendezvous.shard(members, drones, m, 2) == {d for d, o in full.items() if m in o}
    # a member not yet listed (its own token not seen) still counts itself in
    assert rendezvous.shard(["s1"], drones, "s2") == rendezvous.shard(["s1", "s2"], drones, "s2")


def test_balance_over_three_members_and_after_one_leaves():
    drones = [f"drone-{i:05d}" for i in range(6000)]
    for members in (["sup-1", "sup-2", "sup-3"], ["sup-1", "sup-3"]):
        load = Counter(o[0] for o in rendezvous.assign(members, drones).values())
        fair = len(drones) / len(members)
        # binomial spread: 3 sigma is about 4 % of the fair share at this size
        assert all(abs(n - fair) < 0.06 * fair for n in load.values()), load
    assert rendezvous.assign([], ["d1"]) == {"d1": ()}


# BLAKE2b of the ids (personalised "fleetsafe-hrw"), not Python's per-process salted hash():
# these values are the contract every supervisor process agrees on.
PINNED_WEIGHTS = {
    ("sup-1", "d1"): 2372754475431423714,
    ("sup-2", "d1"): 5614713150028839151,
    ("sup-1", "drone-00042"): 16018950762599746791,
    ("a", ""): 12303640441359624547,
}
PINNED_MEMBERS = ["sup-1", "sup-2", "sup-3"]
PINNED_DRONES = ["d00", "d01", "d02", "d03", "d04", "d05"]
PINNED_ASSIGNMENT = {
    "d00": ("sup-2", "sup-3"),
    "d01": ("sup-3", "sup-2"),
    "d02": ("sup-3", "sup-2"),
    "d03": ("sup-2", "sup-1"),
    "d04": ("sup-3", "sup-1"),
    "d05": ("sup-3", "sup-1"),
}

_PRINT_PINNED = (
    "import json\n"
    "from supervisor.deploy import rendezvous as r\n"
    "from tests.deploy.test_rendezvous import PINNED_DRONES, PINNED_MEMBERS, PINNED_WEIGHTS\n"
    "print(json.dumps({\n"
    "    'weights': [r.weight(m, d) for m, d in PINNED_WEIGHTS],\n"
    "    'assignment': r.assign(PINNED_MEMBERS, PINNED_DRONES, 2),\n"
    "}))\n"
)


def test_weights_are_pinned_values():
    for (member, drone), w in PINNED_WEIGHTS.items():
        assert rendezvous.weight(member, drone) == w, (member, drone)
    assert rendezvous.assign(PINNED_MEMBERS, PINNED_DRONES, 2) == PINNED_ASSIGNMENT
    assert rendezvous.owners(["a", "b", "c"], "d1", 3) == ("a", "c", "b")


@pytest.mark.parametrize("hash_seed", ["0", "1", "4242"])
def test_weights_are_stable_across_processes(hash_seed):
    """A fresh interpreter with another string-hash salt computes the same weights and the
    same assignment (a weight built on hash() would differ here)."""
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    out = subprocess.run(
        [sys.executable, "-c", _PRINT_PINNED],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
        env=env,
        cwd=Path(__file__).resolve().parents[2],
    )
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["weights"] == list(PINNED_WEIGHTS.values())
    assert {d: tuple(o) for d, o in got["assignment"].items()} == PINNED_ASSIGNMENT
