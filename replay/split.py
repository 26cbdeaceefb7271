"""Where an audit's two processes divide a log: one re-decides its head, the other its tail.

The state a decision reads is built by every input before it, so each side replays the inputs
it needs in order and re-decides only its own batches. The split is a byte position over the
run's files (previous files' sizes plus a chunk's offset in its file): the *split record* is
the first record other than a decision or a checkpoint (those can fall between the rows of
one batch) in a chunk at or after it; the tail's batches are every
decision batch that starts after the split record (a batch it interrupts stays with the
head). Both sides read the same bytes, so they agree on every boundary without talking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class Split:
    at_bytes: int
    side: Literal["head", "tail"]

    @property
    def head(self) -> bool:
        return self.side == "head"


# Per logged decision, in us, measured on this 2-core box (head and tail timed alone at two
# split points, 20 and 100 drones): what the head pays whatever the split (reading, decoding,
# every check of the logged data), what the tail pays whatever the split (reading, hashing
# every record, replaying every input), and what moves with the split: applying the inputs,
# comparing, and re-deciding, 50 batches per vectorized call (`decide_stacked`): ~40 us per
# batch plus ~1.5 us per drone.
HEAD_FIXED_US = 15.5
TAIL_FIXED_US = 11.5
MOVING_US = 6.0
STACKED_BATCH_US = 40.0
STACKED_ROW_US = 1.5


def head_fraction(n_drones: int) -> float:
    """The head's share of the log's bytes that gives both processes the same work."""
    if n_drones <= 0:
        return 0.5
    moving = MOVING_US + STACKED_ROW_US + STACKED_BATCH_US / n_drones
    share = (TAIL_FIXED_US + moving - HEAD_FIXED_US) / (2.0 * moving)
    return min(0.8, max(0.2, share))
