"""Where an audit's two processes divide a log: one re-decides its head, the other its tail.

The state a decision reads is built by every input before it, so each side replays the inputs
it needs in order and re-decides only its own batches. The split is a byte position over the
run's files (previous files' sizes plus a chunk's offset in its file): the *split record* is
the first input or session record in a chunk at or after it; the tail's batches are every
decision batch that starts after the split record (a batch it interrupts stays with the
head). Both sides read the same bytes, so they agree on every boundary without talking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

# Records that never mark the split (they can fall between the rows of one batch).
NOT_SPLIT_RECORDS = frozenset({"Decision", "Checkpoint"})


@dataclass(frozen=True)
class Split:
    at_bytes: int
    side: Literal["head", "tail"]

    @property
    def head(self) -> bool:
        return self.side == "head"


def head_fraction(n_drones: int) -> float:
    """The head's share of the log's bytes, balancing the two processes' measured costs.

    The head also runs every check of the logged data (~6 us per decision); the tail also
    replays every input and hashes every record. Re-deciding costs ~0.4 ms per batch whatever
    the fleet size, so with few drones per batch the re-decisions dominate and the split is
    near the middle; with many, the checks do, and the tail takes more of the log.
    """
    if n_drones <= 0:
        return 0.5
    # per decision: head ~6 us of checks + its share of batches; tail ~5 us of inputs + hashing
    batch_us_per_decision = 420.0 / n_drones
    head_fixed, tail_fixed = 6.0, 5.0
    share = (tail_fixed + batch_us_per_decision - head_fixed) / (2.0 * batch_us_per_decision)
    return min(0.7, max(0.2, share))
