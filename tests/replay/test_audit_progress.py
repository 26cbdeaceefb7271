"""A long audit says how far it got: bytes read of all the files, rising to the whole."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest

from replay.audit.cli import _Progress
from replay.audit.run import AuditOptions, audit_logs
from tests.replay.conftest import SCENARIO


@pytest.mark.parametrize("two", [False, True])
def test_progress_rises_to_the_size_of_every_file(tmp_path: Path, two: bool) -> None:
    second = tmp_path / "copy.mcap"  # two files: progress counts the bytes of both
    second.write_bytes(SCENARIO.read_bytes())
    calls: list[tuple[int, int]] = []
    opts = AuditOptions(chain_process=two, progress=lambda d, t: calls.append((d, t)))
    audit_logs([SCENARIO, second], opts)
    total = 2 * SCENARIO.stat().st_size
    done = [d for d, _ in calls]
    assert {t for _, t in calls} == {total} and done == sorted(done)
    assert done[-1] == total and len(calls) > 10


def test_the_progress_line_is_throttled_and_ended() -> None:
    out = io.StringIO()
    p = _Progress(out, interval_s=3600.0)
    for done in range(0, 100, 10):
        p(done, 100)
    p(100, 100)
    p.end()
    text = out.getvalue()
    assert text.count("\r") == 2 and "0 %" in text and "(100 %)" in text and text.endswith("\n")


def test_the_cli_writes_progress_to_stderr_only_when_asked() -> None:
    def run(flag: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-m", "supervisor.cli", "audit", str(SCENARIO), "--quiet"]
        cmd += ["--progress", flag]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=120)

    on, off = run("on"), run("off")
    assert "(100 %)" in on.stderr and on.stdout == "" and on.returncode == 0
    assert off.stderr == "" and off.returncode == 0
