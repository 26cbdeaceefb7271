"""`python -m supervisor.recording.bench_writer`: it runs, and the same stream written twice
gives the same digests, with `--configs` too (what comparing two versions of the writer by
their digests needs)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from supervisor.recording import bench_writer


def test_the_bench_prints_both_sides_and_a_stable_digest(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ["--drones", "6", "--batch", "3", "--commands", "60", "--repeat", "2", "--configs"]
    args += ["--stages"]
    args += ["--directory", str(tmp_path / "bench")]
    digests = []
    for _ in range(2):
        assert bench_writer.main(args) == 0
        out = capsys.readouterr().out
        assert re.search(r"decision process \(pack \+ marshal\): +\d+\.\d+ µs", out), out
        assert re.search(r"writer \(unmarshal \+ encode \+ chain \+ MCAP\): +\d+\.\d+ µs", out)
        for stage in ("inputs' records", "batches' records", "LogWriter.write"):
            assert re.search(rf"of which {stage}: +\d+\.\d+ µs", out), (stage, out)
        digests.append(re.findall(r"sha256 ([0-9a-f]{64})", out))
    # the default config's and each of `bench_writer.CONFIGS`', all different, all stable
    assert digests[0] == digests[1]
    assert len(set(digests[0])) == 1 + len(bench_writer.CONFIGS)
