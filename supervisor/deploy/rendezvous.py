"""Rendezvous (highest-random-weight) assignment of drones to supervisors. Pure.

Each (supervisor, drone) pair gets a pseudo-random 64-bit weight from a keyed-free BLAKE2b of
both ids; a drone is served by the `replicas` supervisors of highest weight. Every process that
sees the same set of members computes the same assignment, with no coordination. When a member
leaves, only the drones it served move (each to its next-highest member); when one joins, only
the drones for which it now ranks in the top `replicas` move to it. Expected load per member is
`replicas * len(drones) / len(members)`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence


def weight(member: str, drone: str) -> int:
    digest = hashlib.blake2b(
        member.encode() + b"\x00" + drone.encode(), digest_size=8, person=b"fleetsafe-hrw"
    ).digest()
    return int.from_bytes(digest, "big")


def owners(members: Sequence[str], drone: str, replicas: int = 1) -> tuple[str, ...]:
    """The members serving `drone`, best first (ties, which need a 64-bit collision, by id)."""
    if replicas < 1:
        raise ValueError("replicas must be at least 1")
    ranked = sorted(members, key=lambda m: (weight(m, drone), m), reverse=True)
    return tuple(ranked[:replicas])


def assign(
    members: Iterable[str], drones: Iterable[str], replicas: int = 1
) -> dict[str, tuple[str, ...]]:
    """drone -> its owners; empty tuples when there are no members."""
    unique = sorted(set(members))
    return {d: owners(unique, d, replicas) for d in drones}


def shard(
    members: Iterable[str], drones: Iterable[str], member: str, replicas: int = 1
) -> frozenset[str]:
    """The drones `member` serves (it counts as a member whether listed or not)."""
    everyone = sorted({*members, member})
    return frozenset(d for d in drones if member in owners(everyone, d, replicas))
