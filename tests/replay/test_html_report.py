"""The HTML report is self-contained and renders in headless Chromium (screenshot kept)."""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from supervisor.cli import main
from tests.replay.conftest import SCENARIO

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _report(tmp_path: Path) -> Path:
    html = tmp_path / "report.html"
    assert main(["audit", str(SCENARIO), "--html", str(html), "--quiet"]) == 0
    return html


def test_report_is_self_contained(tmp_path: Path) -> None:
    text = _report(tmp_path).read_text()
    assert "<script" not in text and "<link" not in text and "src=" not in text
    # the only URL is the SVG namespace, which browsers never fetch
    assert set(re.findall(r"https?://[^\s\"']+", text)) == {"http://www.w3.org/2000/svg"}
    assert text.count("<svg") == 3 + 3 + 1  # speed/cap and distance per drone, trajectories
    assert "Distance to the nearest person, coloured by speed" in text
    assert "1500 of 1500 outputs within their cap" in text


def test_report_renders_in_headless_chromium(tmp_path: Path) -> None:
    """Skipped on a developer's machine without chromium; in CI (CI=true, where .ci/run
    installs it or fails) a missing browser fails the test instead of hiding it."""
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but chromium is not installed (.ci/run installs it with apt-get)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    html = _report(tmp_path)
    shot = tmp_path / "audit-report.png"
    assert CHROMIUM is not None
    proc = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            f"--screenshot={shot}",
            "--window-size=1200,2600",
            html.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (1200, 2600)
    assert len(data) > 50_000  # plots and tables, not a blank page
    print(f"\nscreenshot kept: {shot}")
