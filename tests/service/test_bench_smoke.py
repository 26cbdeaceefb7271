"""`fleetsafe bench e2e` runs end to end (figures are printed, never asserted)."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_bench_e2e_smoke() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "bench", "e2e", "--drones", "5",
         "--duration", "1", "--repeat", "2", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    (result,) = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["drones"] == 5 and result["runs"] == 2
    relay, sup = result["relay"], result["supervisor"]
    assert relay["served_per_s"] > 0 and sup["served_per_s"] > 0
    assert sup["cpu_main_us"] > 0 and sup["cpu_children_us"] > 0  # recording on: a writer
    assert relay["cpu_main_us"] > 0
    for run in (relay, sup):  # the sender's longest late wake-up, beside its p99
        assert run["host_max_ms"] >= run["host_p99_ms"] >= 0.0
    assert "ms late; the decision loop busy" in out.stdout
    assert "inputs superseded in its inbox: " in out.stdout


def test_the_fleet_target_is_judged_part_by_part() -> None:
    from supervisor.service.bench import fleet_target

    relay = {"p99_ms": 4.0}
    ok = fleet_target({"answered": 0.985, "hovers": 0, "p99_ms": 9.0}, relay)
    assert ok.count(": met") == 3 and "(9.0)" in ok
    bad = fleet_target({"answered": 0.97, "hovers": 2, "p99_ms": 9.5}, relay)
    assert bad.count(": missed") == 3
