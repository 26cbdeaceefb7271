"""`fleetsafe bench capacity`: its bisection and what a run prints (figures, never asserted)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from supervisor.service.bench_capacity import bisect, sustained
from supervisor.service.bench_recv import summarize


@pytest.mark.parametrize("threshold", [1, 7, 100, 333, 999, 1000])
def test_bisection_brackets_the_threshold_within_its_resolution(threshold: int) -> None:
    calls: list[int] = []

    def ok(n: int) -> bool:
        calls.append(n)
        return n <= threshold

    best, failed = bisect(1, 1000, ok, 0.1)
    if threshold >= 1000:
        assert (best, failed) == (1000, None)
        return
    assert best is not None and failed is not None
    assert best <= threshold < failed  # every size tried was judged by ok itself
    assert failed - best <= max(1, -(-best // 10))  # within 10 % of the lower end
    assert len(calls) <= 2 + 10  # two ends, then halving 999 sizes
    assert len(set(calls)) == len(calls)  # no size run twice


def test_bisection_says_when_even_the_smallest_fleet_fails() -> None:
    assert bisect(50, 500, lambda n: False, 0.1) == (None, 50)


def test_sustained_means_answered_enough_and_no_hover() -> None:
    assert sustained({"answered": 0.99, "hovers": 0}, 0.98)
    assert not sustained({"answered": 0.99, "hovers": 1}, 0.98)
    assert not sustained({"answered": 0.97, "hovers": 0}, 0.98)


def test_the_receiver_reports_the_longest_stretch_with_no_drone_served() -> None:
    """A whole-fleet hover shows as a gap in served replies, window edges included."""
    ms = 1_000_000
    served = b'{"binding":"force","cmd_stamp_ns":0}'
    hover = b'{"binding":"pose_stale","cmd_stamp_ns":0}'
    key = "fleetsafe/drone/b{}/cmd_vel_limited"
    got = [(10 * ms, key.format(0), served), (20 * ms, key.format(1), served)]
    got += [(t * ms, key.format(0), hover) for t in range(30, 400, 10)]  # everyone hovers
    got += [(400 * ms, key.format(1), served), (2000 * ms, key.format(0), served)]
    out = summarize(got, (0, 1000 * ms), 1.0)
    assert out["served"] == 3 and out["hovers"] == 37
    assert out["fleet_served_gap_ms"] == pytest.approx(600.0)  # from 400 ms to the window's end
    assert out["served_each_s"] == [3]  # the one whole second of the window: 10, 20, 400 ms


@pytest.mark.slow
def test_a_small_run_finds_a_capacity_and_prints_the_overload_row() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "bench", "capacity", "--low", "2", "--high",
         "4", "--duration-s", "0.5", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr + out.stdout
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert [s["drones"] for s in result["steps"]][:2] == [2, 4]
    over = result["overload"]
    base = result["sustained"]
    assert base in (2, 3, 4) and over["drones"] == max(base + 1, 2 * base)
    assert over["supervisor"]["drones_heard"] == over["drones"]
    assert "whole-fleet hover:" in out.stdout and "beside the relay" in out.stdout
    # the loop's busy fraction over each window, read from the supervisor's status
    assert "loop busy" in out.stdout and "the decision loop busy" in out.stdout
    assert all(s["supervisor"]["loop_busy"] > 0.0 for s in result["steps"])


def test_the_loops_busy_fraction_is_read_between_two_status_replies() -> None:
    from supervisor.service.bench import loop_busy

    before = {"uptime_s": 10.0, "loop": {"busy_s": 2.0}}
    after = {"uptime_s": 14.0, "loop": {"busy_s": 5.0}}
    assert loop_busy(before, after) == pytest.approx(0.75)
    assert math.isnan(loop_busy({}, after))  # a status that did not answer: unknown, not 0


def test_the_inputs_superseded_are_read_between_two_status_replies() -> None:
    from supervisor.service.bench import superseded

    before = {"loop": {"inbox_superseded": 120}}
    after = {"loop": {"inbox_superseded": 1320}}
    assert superseded(before, after) == 1200.0
    assert math.isnan(superseded(before, {}))  # unknown, not 0


def test_a_long_run_prints_its_answered_fraction_second_by_second() -> None:
    from supervisor.service.bench import _over_time

    each = [1000] * 8 + [500, 900]  # 1,000 commands offered a second; one dip
    line = _over_time({"served_each_s": each}, 1000.0)
    assert "worst 50.0%" in line and "median 100.0%" in line and "(10 s)" in line
    assert _over_time({"served_each_s": each[:9]}, 1000.0) == ""  # a short run: nothing


def test_the_loop_threads_split_is_read_between_two_status_replies() -> None:
    """`bench e2e` and `bench capacity` split the loop's busy fraction into its thread's time
    on a CPU and waiting for one, from the status counters; unknown (NaN) without them."""
    from supervisor.service.bench import loop_thread

    before = {"uptime_s": 10.0, "loop": {"thread_on_cpu_s": 3.0, "thread_waiting_for_cpu_s": 1.0}}
    after = {"uptime_s": 14.0, "loop": {"thread_on_cpu_s": 5.6, "thread_waiting_for_cpu_s": 1.8}}
    on_cpu, waiting = loop_thread(before, after)
    assert on_cpu == pytest.approx(0.65) and waiting == pytest.approx(0.2)
    assert all(math.isnan(v) for v in loop_thread({}, after))
    assert all(math.isnan(v) for v in loop_thread({"uptime_s": 10.0, "loop": {}}, after))
