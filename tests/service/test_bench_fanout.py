"""`fleetsafe bench fanout` runs end to end: figures are printed, never asserted."""

import json
import subprocess
import sys

import pytest

from supervisor.service import bench_fanout
from tests.service.probe_imports import non_stdlib_imports


def test_probe_imports_nothing_of_fleetsafe() -> None:
    """The measuring processes run fanout_probe.py by path; it must load only stdlib + zenoh."""
    assert non_stdlib_imports(bench_fanout.PROBE) == {"zenoh"}


def test_bad_mode_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from supervisor.cli import main

    assert main(["bench", "fanout", "--modes", "pub,nope"]) == 2
    assert "'nope': not one of pub, str" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_fanout_smoke() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "bench", "fanout", "--keys", "3",
         "--modes", "pub,str,pub+in", "--drones", "20", "--duration", "0.5", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    results = json.loads(out.stdout.strip().splitlines()[-1])
    assert [(r["keys"], r["mode"]) for r in results] == [(3, "pub"), (3, "str"), (3, "pub+in")]
    for r in results:
        assert r["sent"] > 0 and 0 < r["relayed"] <= r["sent"]
        assert 0 < r["received"] <= r["relayed"]
