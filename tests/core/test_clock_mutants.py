"""The manual clock that tests and replay drive (supervisor/core/clock.py).

Found by mutation testing (docs/mutation.md, "the stop envelope, the audit and the remaining core
modules"): its default start and `advance` were reached only by tests outside the mutation
selection (zenoh service tests), so no selected test failed when they changed.
"""

from __future__ import annotations

from supervisor.core.clock import ManualClock


def test_a_manual_clock_starts_at_zero_and_moves_only_when_told() -> None:
    clock = ManualClock()
    assert clock.now_ns() == 0
    clock.advance(1_500)
    clock.advance(2)
    assert clock.now_ns() == 1_502
    clock.set(7)
    assert clock.now_ns() == 7
    assert ManualClock(10**18).now_ns() == 10**18
