"""`fleetsafe bench loop`: the decision loop stepped in process; figures printed, never
asserted. What is checked: it serves every command it is given, with the recorder too, and
its split of an iteration's cost is the least-squares line it says it is."""

from __future__ import annotations

import math

import pytest

from supervisor.cli import main
from supervisor.service import bench_loop


def test_fixed_and_marginal_is_the_line_through_cpu_per_iteration() -> None:
    # 1 command: 110 µs per iteration; 10 commands at 20 µs each: 200 µs per iteration
    fixed, marginal = bench_loop.fixed_and_marginal([1, 10], [110.0, 20.0])
    assert math.isclose(fixed, 100.0) and math.isclose(marginal, 10.0)


def test_every_command_filled_in_is_served_and_answered() -> None:
    config = bench_loop.fleet_config(4, None)
    rig = bench_loop._Rig(4, None, config)
    rig.cpu_per_command_us(4, 40)  # every drone posed
    before = rig.transport.published
    rig.fill(3)
    rows = rig.sup.step(False)
    assert sorted(rows) == sorted({(rig.next_drone - 3 + m) % 4 for m in range(3)})
    assert rig.transport.published - before >= 3  # a limited command each (caps when due)
    assert rig.sup.outputs.hovering()["count"] == 0  # fresh poses: no fail-safe answer


@pytest.mark.parametrize("record", [False, True])
def test_bench_loop_prints_a_row_per_batch(
    record: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["bench", "loop", "--drones", "5", "--batches", "1,5", "--commands", "20",
            "--repeat", "1"] + (["--record"] if record else [])  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in out if line.split() and line.split()[0] in ("1", "5")]
    assert [r[0] for r in rows] == ["1", "5"]
    assert all(float(r[1]) > 0 for r in rows)
    assert len(rows[0]) == (6 if record else 5)
    assert any(line.startswith("per iteration ≈") for line in out)


def test_a_batch_larger_than_the_fleet_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "loop", "--drones", "3", "--batches", "1,4"]) == 2
    assert "--batches [4]: each must be 1..3" in capsys.readouterr().err
