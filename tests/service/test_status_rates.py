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
