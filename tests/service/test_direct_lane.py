"""The direct lane: an idle supervisor serves a command on the delivering thread; a busy one
leaves it to the loop. The in-memory transport delivers on the publisher's thread, so "served
before `put` returned" means "served by the direct lane"."""

from __future__ import annotations

import time

import pytest

from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import InMemoryTransport
from supervisor.wire import keys
from tests.service.test_supervisor_loop import Rig, config


def _started(rig: Rig) -> Rig:
    rig.sup.start()  # the loop thread runs; the manual clock keeps decisions deterministic
    rig.persons(50.0)
    rig.pose("d1")
    _idle(rig)
    return rig


def _idle(rig: Rig) -> None:
    """Wait until the loop has applied what is pending and is between iterations."""
    _wait_for(lambda: len(rig.sup.inbox) == 0 and not rig.sup._lock.locked())


def _wait_for(pred, timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline, "timed out waiting for the loop"
        time.sleep(0.002)


@pytest.fixture
def rig():
    r = Rig(config(watchdog_hz=1.0))  # ticks (which hold the lock) out of the way
    yield r
    r.sup.stop()


def test_idle_supervisor_serves_a_command_before_put_returns(rig: Rig) -> None:
    _started(rig)
    rig.cmd("d1", 1.0)
    (msg,) = rig.limited("d1")  # already there: served on this thread
    assert msg["velocity_mps"] == [1.0, 0.0, 0.0] and msg["binding"] == "platform"
    assert rig.sup.stats.direct == 1
    kinds = [k for k, _ in rig.sink.inputs]
    assert kinds[-1] == "cmd_vel" and "pose" in kinds  # the pose pending before it was applied


def test_busy_loop_leaves_the_command_to_the_loop(rig: Rig) -> None:
    _started(rig)
    with rig.sup._lock:  # an iteration in progress on the loop thread
        rig.cmd("d1", 1.0)
        assert rig.limited("d1") == []  # not served here, and the callback did not wait
    _wait_for(lambda: len(rig.limited("d1")) == 1)
    assert rig.sup.stats.direct == 0


def test_the_lane_closes_while_its_share_of_the_receive_thread_is_spent(rig: Rig) -> None:
    _started(rig)
    rig.sup._direct_after_ns = time.perf_counter_ns() + 10**12  # as after a long iteration
    rig.cmd("d1", 1.0)
    assert rig.limited("d1") == []
    _wait_for(lambda: len(rig.limited("d1")) == 1)
    assert rig.sup.stats.direct == 0


def test_pending_inputs_send_the_command_to_the_loop(rig: Rig) -> None:
    _started(rig)
    rig.sup.inbox.push("pose", keys.pose("d2"), b"{}", wake=False)  # the loop has work queued
    rig.cmd("d1", 1.0)
    assert rig.limited("d1") == []
    _wait_for(lambda: len(rig.limited("d1")) == 1)


def test_direct_commands_off_always_queues() -> None:
    rig = Rig(config(direct_commands=False, watchdog_hz=1.0))
    try:
        _started(rig)
        rig.cmd("d1", 1.0)
        assert rig.limited("d1") == []
        _wait_for(lambda: len(rig.limited("d1")) == 1)
        assert rig.sup.stats.direct == 0
    finally:
        rig.sup.stop()


def test_a_failing_direct_iteration_is_counted_and_never_raises(rig: Rig, monkeypatch) -> None:
    _started(rig)

    def boom(tick: bool) -> list[int]:
        raise RuntimeError("injected")

    monkeypatch.setattr(rig.sup, "step", boom)
    _idle(rig)
    rig.cmd("d1", 1.0)  # the transport's callback must not see the exception
    assert rig.sup.stats.errors == 1 and not rig.sup._lock.locked()


def test_stepping_by_hand_never_uses_the_lane() -> None:
    sup = Supervisor(config(), InMemoryTransport())
    sup.connect()  # no start(): tests and replay drive step() themselves
    sup.on_command(keys.cmd_vel("d1"), b'{"stamp_ns": 1, "velocity_mps": [0, 0, 0]}')
    assert len(sup.inbox) == 1 and sup.stats.direct == 0


def test_after_stop_a_late_command_never_reaches_the_closed_sink() -> None:
    rig = Rig(config(watchdog_hz=1.0))
    _started(rig)
    rig.sup.stop()
    assert rig.sink.closed
    n_inputs = len(rig.sink.inputs)
    rig.cmd("d1", 1.0)  # the transport is still open: its callback still runs
    assert len(rig.sink.inputs) == n_inputs and rig.limited("d1") == []
    assert len(rig.sup.inbox) == 1 and rig.sup.stats.direct == 0
