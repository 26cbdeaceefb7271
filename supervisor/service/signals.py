"""Clean stop on SIGINT or SIGTERM: an event the main loop waits on."""

from __future__ import annotations

import signal
import threading
import time

POLL_S = 0.2  # how often a waiting main thread looks again


def stop_event_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM (call from the main thread)."""
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def wait_for_stop(stop: threading.Event, duration_s: float | None = None) -> None:
    """Until `stop` is set (by a signal handler) or `duration_s` has passed, waking every
    POLL_S. Never one wait without a timeout: a signal may be delivered to one of zenoh's
    threads, and Python runs its handler in the main thread only once that thread runs
    bytecode again, so a main thread blocked on a lock with no timeout does not see SIGTERM
    (a router ignored it until it was killed, 17 Dec)."""
    deadline = None if duration_s is None else time.monotonic() + duration_s
    while not stop.wait(POLL_S):
        if deadline is not None and time.monotonic() >= deadline:
            return
