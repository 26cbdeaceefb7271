"""The garbage collector of a long-running process of fleetsafe: its start-up heap frozen, its
youngest generation collected after GEN0_THRESHOLD allocations (the decision process, its
shards and the recorder's writer process)."""

from __future__ import annotations

import gc

# Allocations of container objects (net of those freed) between two youngest-generation
# collections; CPython's default is 700. Nearly everything the loop makes per input (tuples,
# lists, the inputs' values) is freed by its reference count within an iteration, so at the
# default a collection ran ~50 times a second at 1,000 drones and walked only what was alive at
# that moment: 500-800 collections over a 16 s `fleetsafe bench e2e --drones 1000` run took
# 540-690 ms in all (~4 % of the process), with pauses up to 22 ms. At 20,000: 1-2 collections,
# 11-22 ms in all (status `gc`, 18 Dec, issue 20). Reference cycles, which only a collection
# frees, are rare here; each waits at most 20,000 allocations.
GEN0_THRESHOLD = 20_000


def freeze_startup_heap() -> None:
    """Once serving starts: move every object built so far (modules, profiles and their force
    tables, the state arrays' wrappers, zenoh's entities) out of the garbage collector's view
    (`gc.freeze`). They live as long as the process, and a full collection no longer walks
    them: at 500 drones its longest pause fell from 161 ms to 36 ms, and a pause that long
    delays one iteration by as much, enough to make every drone's pose look stale (issue 20).
    Objects made later are collected as before, the youngest generation after GEN0_THRESHOLD
    allocations rather than CPython's 700 (see there).

    The recorder's writer process does the same once its log is open (`writer_loop.serve`):
    it too frees nearly everything it makes (an unmarshalled message's tuples, each record's
    bytes) within one message, and its youngest-generation collections took 3.7 % of its
    samples (py-spy, `fleetsafe bench e2e --drones 500`)."""
    gc.freeze()
    _, gen1, gen2 = gc.get_threshold()
    gc.set_threshold(GEN0_THRESHOLD, gen1, gen2)
