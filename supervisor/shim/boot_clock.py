"""PX4's clock (µs since its boot) mapped to the fleet's (ns since the UNIX epoch).

PX4 stamps its messages, and its zenoh attachments, with `hrt_absolute_time()`: microseconds
since the flight controller booted. The fleet wants epoch nanoseconds. Each sample gives one
estimate of the offset, `arrival wall time - PX4 time`, too large by that sample's transport
delay and never too small; the least estimate seen within `window_ns` (on the shim's monotonic
clock) is the offset used, so a mapped stamp is never later than the sample's arrival and is
early by at most the fastest recent sample's delay. The window lets the estimate follow the
two clocks' drift and a step of the wall clock. A PX4 time that goes backwards (the flight
controller rebooted) discards the history.
"""

from __future__ import annotations

from collections import deque


class BootClock:
    def __init__(self, window_ns: int = 2_000_000_000) -> None:
        self.window_ns = window_ns
        self._estimates: deque[tuple[int, int]] = deque()  # (arrival monotonic ns, offset ns)
        self._last_px4_us: int | None = None
        self.reboots = 0

    def observe(self, px4_us: int, arrival_wall_ns: int, arrival_mono_ns: int) -> None:
        """One sample's PX4 time (its attachment time or its `timestamp`) and its arrival."""
        if self._last_px4_us is not None and px4_us < self._last_px4_us:
            self._estimates.clear()
            self.reboots += 1
        self._last_px4_us = px4_us
        offset = arrival_wall_ns - px4_us * 1000
        # a monotonic deque: an older estimate at or above a newer one can never be the minimum
        while self._estimates and self._estimates[-1][1] >= offset:
            self._estimates.pop()
        self._estimates.append((arrival_mono_ns, offset))
        while self._estimates[0][0] < arrival_mono_ns - self.window_ns:
            self._estimates.popleft()

    def to_epoch_ns(self, px4_us: int) -> int | None:
        """`px4_us` in epoch ns, or None before the first observation."""
        if not self._estimates:
            return None
        return px4_us * 1000 + self._estimates[0][1]
