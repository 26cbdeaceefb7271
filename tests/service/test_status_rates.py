"""What two status reads say about a supervisor's load (pure: no zenoh)."""

import math

from supervisor.service import status_rates


def _status(uptime_s: float, served: int, busy_s: float, process_s: float, writer_s: float,
            dropped: int = 0, rejected: int = 0, hovering: int = 0) -> dict:  # fmt: skip
    return {
        "supervisor_id": "sup-1",
        "uptime_s": uptime_s,
        "drones": 500,
        "loop": {"commands_served": served, "busy_s": busy_s},
        "cpu": {"process_s": process_s, "writer_s": writer_s, "cores": 2},
        "recording": {"dropped": dropped},
        "rejected": {"total": rejected},
        "hovering": {
            "count": hovering,
            "by_reason": {"pose_stale": hovering} if hovering else {},
            "drones": [f"d{i}" for i in range(min(hovering, 50))],
        },
    }


def test_two_reads_give_the_rates_between_them() -> None:
    before = _status(100.0, 1_000_000, 40.0, 60.0, 20.0, dropped=3, rejected=10)
    after = _status(110.0, 1_250_000, 49.0, 68.5, 24.0, dropped=5, rejected=11, hovering=2)
    x = status_rates.load(after, before)
    assert not x.since_start and x.window_s == 10.0 and x.drones == 500
    assert x.served_per_s == 25_000.0
    assert math.isclose(x.busy_fraction, 0.9)
    assert math.isclose(x.process_us_per_cmd, 34.0) and math.isclose(x.writer_us_per_cmd, 16.0)
    assert math.isclose(x.us_per_cmd, 50.0) and math.isclose(x.cores, 1.25)
    assert x.cores_available == 2 and x.hovering == 2 and x.hovering_by_reason == {"pose_stale": 2}
    assert (x.dropped, x.rejected) == (2, 1)
    text = status_rates.describe(x)
    assert "25,000 commands served/s over 10.0 s" in text and "loop busy 90 %" in text
    assert "50.0 µs per served command (34.0 supervisor + 16.0 writer), 1.25 cores of 2" in text
    assert "hovering now: 2 (pose_stale 2: d0, d1); records dropped 2; inputs refused 1" in text
    many = status_rates.load(_status(1.0, 10, 0.5, 0.1, 0.1, hovering=120))
    assert many.hovering_drones == tuple(f"d{i}" for i in range(50))
    line = status_rates.describe(many).splitlines()[1]
    assert "(pose_stale 120: d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 and 110 more)" in line


def test_one_read_gives_the_averages_since_the_start() -> None:
    x = status_rates.load(_status(50.0, 100_000, 10.0, 6.0, 1.0))
    assert x.since_start and x.window_s == 50.0 and x.served_per_s == 2_000.0
    assert math.isclose(x.us_per_cmd, 70.0)
    assert "since start (50 s)" in status_rates.describe(x)


def test_nothing_served_and_an_older_reply_without_cpu_do_not_raise() -> None:
    idle = status_rates.load(_status(20.0, 7, 1.0, 2.0, 0.5), _status(10.0, 7, 0.5, 1.5, 0.4))
    assert idle.served_per_s == 0.0 and math.isnan(idle.us_per_cmd)
    assert math.isclose(idle.cores, 0.06)
    assert "CPU no command served, 0.06 cores of 2" in status_rates.describe(idle)
    old = {"supervisor_id": "old", "uptime_s": 5.0, "loop": {"commands_served": 10}}
    x = status_rates.load(old)
    assert x.served_per_s == 2.0 and x.us_per_cmd == 0.0 and x.cores_available is None
    assert x.hovering == 0 and x.dropped == 0


def test_a_supervisor_restarted_between_two_reads_counts_from_its_new_start() -> None:
    before = _status(1000.0, 9_000_000, 500.0, 600.0, 200.0)
    x = status_rates.load(_status(10.0, 20_000, 2.0, 1.5, 0.5), before)
    assert x.since_start and x.window_s == 10.0 and x.served_per_s == 2_000.0
    assert math.isclose(x.us_per_cmd, 100.0)


def test_the_inputs_superseded_are_counted_between_two_reads() -> None:
    before = _status(100.0, 1_000_000, 40.0, 60.0, 20.0)
    after = _status(110.0, 1_250_000, 49.0, 68.5, 24.0)
    before["loop"]["inbox_superseded"], after["loop"]["inbox_superseded"] = 1_000, 13_500
    before["received"] = {"pose": 40_000, "cmd_vel": 200_000, "detections": 100}
    after["received"] = {"pose": 90_000, "cmd_vel": 450_000, "detections": 200}
    x = status_rates.load(after, before)
    assert (x.superseded, x.received) == (12_500, 300_100)
    assert "inputs superseded 12500 (4.2% of those received)" in status_rates.describe(x)
    old = status_rates.load(_status(10.0, 100, 1.0, 1.0, 0.0))  # a reply without the counters
    assert (old.superseded, old.received) == (0, 0)
    assert status_rates.describe(old).endswith("inputs superseded 0")


def test_the_loop_threads_time_on_a_cpu_and_waiting_for_one_is_split_out() -> None:
    """Two reads with the loop thread's schedstat counters: its busy fraction is split into
    the time it ran and the time it was runnable but waited for a core (a box short of cores)."""
    before = _status(100.0, 1_000_000, 40.0, 60.0, 20.0)
    after = _status(110.0, 1_250_000, 49.0, 68.5, 24.0)
    before["loop"].update(thread_on_cpu_s=30.0, thread_waiting_for_cpu_s=5.0)
    after["loop"].update(thread_on_cpu_s=36.6, thread_waiting_for_cpu_s=7.1)
    x = status_rates.load(after, before)
    assert math.isclose(x.loop_on_cpu_fraction, 0.66)
    assert math.isclose(x.loop_waiting_fraction, 0.21)
    assert "loop busy 90 % (on a CPU 66 %, waiting for one 21 %); CPU" in status_rates.describe(x)
    since_start = status_rates.load(after)  # one read: since the loop started
    assert math.isclose(since_start.loop_on_cpu_fraction, 36.6 / 110.0)


def test_without_the_loop_threads_counters_nothing_is_made_up() -> None:
    """Not Linux (the counters null), an older supervisor (none), or only one read of two has
    them: the split is unknown, not zero, and `describe` leaves it out."""
    plain = _status(110.0, 1_250_000, 49.0, 68.5, 24.0)
    nulls = _status(110.0, 1_250_000, 49.0, 68.5, 24.0)
    nulls["loop"].update(thread_on_cpu_s=None, thread_waiting_for_cpu_s=None)
    with_them = _status(120.0, 1_500_000, 58.0, 77.0, 28.0)
    with_them["loop"].update(thread_on_cpu_s=40.0, thread_waiting_for_cpu_s=8.0)
    for x in (
        status_rates.load(plain),
        status_rates.load(nulls, _status(100.0, 1_000_000, 40.0, 60.0, 20.0)),
        status_rates.load(with_them, plain),  # the earlier read has none
    ):
        assert math.isnan(x.loop_on_cpu_fraction) and math.isnan(x.loop_waiting_fraction)
        assert "loop busy" in status_rates.describe(x)
        assert "on a CPU" not in status_rates.describe(x)


def test_a_threads_schedstat_is_read_for_this_process() -> None:
    """`proc_cpu.thread_sched_s`: the calling thread's time on a CPU grows as it works; a
    thread that is not this process's reads as None (unknown), never as zero."""
    import sys
    import threading
    import time

    from supervisor.service import proc_cpu

    if sys.platform != "linux":
        assert proc_cpu.thread_sched_s(threading.get_native_id()) is None
        return
    me = threading.get_native_id()
    first = proc_cpu.thread_sched_s(me)
    assert first is not None and first[0] > 0.0 and first[1] >= 0.0
    t_end = time.thread_time() + 0.05
    while time.thread_time() < t_end:  # 50 ms of this thread's CPU
        pass
    second = proc_cpu.thread_sched_s(me)
    assert second is not None and second[0] - first[0] >= 0.04 and second[1] >= first[1]
    assert proc_cpu.thread_sched_s(2**31 - 1) is None


def test_a_recorder_that_cannot_write_is_said_in_the_status() -> None:
    before = _status(100.0, 1_000_000, 40.0, 60.0, 20.0)
    after = _status(110.0, 1_250_000, 49.0, 68.5, 24.0, dropped=900)
    error = (
        "writer could not restart: OSError: [Errno 28] No space left on device (next try in 4 s)"
    )
    after["recording"].update(error=error, last_writer_failure="the writer failed: OSError: x")
    text = status_rates.describe(status_rates.load(after, before))
    assert "records dropped 900" in text and f"\n  recording: {error}" in text
    assert "\n  last writer lost: the writer failed: OSError: x" in text
    assert "recording:" not in status_rates.describe(status_rates.load(before, None))


def test_a_writer_that_has_not_flushed_for_long_is_said_in_the_status() -> None:
    before = _status(100.0, 1_000_000, 40.0, 60.0, 20.0)
    after = _status(110.0, 1_250_000, 49.0, 68.5, 24.0, dropped=4000)
    after["recording"]["writer_silent_s"] = 12.3
    text = status_rates.describe(status_rates.load(after, before))
    assert "recording: the writer has not flushed for 12 s (its disk may hang" in text
    after["recording"]["writer_silent_s"] = 0.4
    assert "recording:" not in status_rates.describe(status_rates.load(after, before))
