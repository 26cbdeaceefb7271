import threading
import time

from supervisor.core.clock import ManualClock
from supervisor.service.inbox import Doorbell, Inbox


def test_newest_per_key_in_first_arrival_order() -> None:
    inbox = Inbox(ManualClock(5))
    inbox.push("pose", "k/a/pose", b"p1")
    inbox.push("cmd_vel", "k/a/cmd_vel", b"c1")
    inbox.push("pose", "k/a/pose", b"p2")
    items = inbox.drain()
    assert [(k, p) for _, k, p, _, _ in items] == [("k/a/pose", b"p2"), ("k/a/cmd_vel", b"c1")]
    assert inbox.superseded == 1 and inbox.drain() == []
    assert inbox.received == {"pose": 2, "cmd_vel": 1, "detections": 0}


def test_bounded_by_keys() -> None:
    inbox = Inbox(ManualClock(), max_keys=2)
    for k in range(5):
        inbox.push("cmd_vel", f"k/{k}", b"x")
    inbox.push("cmd_vel", "k/0", b"y")  # an already pending key is still updated
    assert len(inbox) == 2 and inbox.dropped == 3
    assert dict((k, p) for _, k, p, _, _ in inbox.drain()) == {"k/0": b"y", "k/1": b"x"}


def test_concurrent_pushes_are_never_lost() -> None:
    inbox = Inbox(ManualClock())
    got: set[str] = set()

    def producer(t: int) -> None:
        for k in range(2000):
            inbox.push("cmd_vel", f"t{t}/{k}", b"x")

    threads = [threading.Thread(target=producer, args=(t,)) for t in range(2)]
    for th in threads:
        th.start()
    while any(th.is_alive() for th in threads):
        got.update(k for _, k, _, _, _ in inbox.drain())
    got.update(k for _, k, _, _, _ in inbox.drain())
    assert len(got) == 4000


def test_wait_returns_when_items_arrive() -> None:
    inbox = Inbox(ManualClock())
    timer = threading.Timer(0.05, inbox.push, args=("pose", "k", b"x"))
    t0 = time.monotonic()
    timer.start()
    inbox.wait(5.0)
    assert time.monotonic() - t0 < 2.0  # woken by the push, not by the timeout
    timer.join()
    assert len(inbox) == 1


def test_the_doorbell_is_an_event_for_one_waiter() -> None:
    bell = Doorbell()
    assert not bell.is_set()
    t0 = time.monotonic()
    bell.wait_and_clear(0.05)  # nobody rang: the timeout
    assert time.monotonic() - t0 >= 0.04 and not bell.is_set()
    bell.set()
    bell.set()  # ringing twice is ringing once, and never raises
    assert bell.is_set()
    t0 = time.monotonic()
    bell.wait_and_clear(5.0)  # rung before the wait: no sleep, and the ring is taken
    assert time.monotonic() - t0 < 1.0 and not bell.is_set()
    bell.set()
    bell.clear()
    assert not bell.is_set()
    bell.wait_and_clear(-1.0)  # a deadline already passed: no wait, no error
    assert not bell.is_set()


def test_a_ring_from_another_thread_ends_the_wait_and_none_is_lost() -> None:
    bell = Doorbell()
    for _ in range(200):  # a ring racing the start of the wait is never lost
        ringer = threading.Thread(target=bell.set)
        ringer.start()
        t0 = time.monotonic()
        bell.wait_and_clear(3.0)
        assert time.monotonic() - t0 < 2.0  # woken by the ring, not by the timeout
        ringer.join()
        assert not bell.is_set()


def test_wait_with_an_input_pending_does_not_sleep() -> None:
    inbox = Inbox(ManualClock())
    inbox.push("pose", "k", b"x")
    t0 = time.monotonic()
    inbox.wait(5.0)
    assert time.monotonic() - t0 < 1.0 and len(inbox) == 1
