"""`fleetsafe test`: the table, JUnit XML, exit codes; run as a real subprocess."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import tomli_w

from tests.scenarios.builders import BASE, expect


def _fleetsafe(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "supervisor.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _write(path: Path, doc: dict[str, object]) -> Path:
    path.write_bytes(tomli_w.dumps(doc).encode())
    return path


def test_table_junit_and_exit_code(tmp_path: Path) -> None:
    good = _write(
        tmp_path / "good.scenario.toml", expect(dict(BASE, name="good"), {"check": "cap_respected"})
    )
    _write(
        tmp_path / "bad.scenario.toml",
        expect(
            dict(BASE, name="bad"),
            {"check": "cap_respected"},
            {"check": "throughput_ratio", "min_ratio": 0.99, "name": "fast enough"},
        ),
    )
    broken = tmp_path / "broken.scenario.toml"
    broken.write_text('format = "fleetsafe-scenario/1"\nname = "broken"\n')
    junit = tmp_path / "out" / "junit.xml"
    junit.parent.mkdir()
    r = _fleetsafe("test", str(good), "--junit", str(junit))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "scenario  check" in r.stdout and "good      cap_respected" in r.stdout
    r = _fleetsafe("test", str(tmp_path), "--junit", str(junit))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAILED" in r.stdout and "fast enough: FAILED" in r.stdout
    assert "ERROR" in r.stdout and "drones: a generated scenario needs" in r.stdout
    root = ET.fromstring(junit.read_bytes())
    assert root.tag == "testsuites"
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == ("4", "1", "1")
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert set(suites) == {"good", "bad", "broken.scenario.toml"}
    failed = suites["bad"].findall("testcase/failure")
    assert len(failed) == 1 and "fast enough" in (failed[0].get("message") or "")
    for case in root.iter("testcase"):
        assert case.get("classname") and case.get("name") and case.get("time") is not None


def test_records_logs_the_audit_reads(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.scenario.toml", expect(BASE, {"check": "cap_respected"}))
    r = _fleetsafe("test", str(path), "--record", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stdout + r.stderr
    (log,) = (tmp_path / "logs" / "small-hall").glob("*.mcap")
    a = _fleetsafe("audit", str(log))
    assert a.returncode == 0 and "fleetsafe audit: WARN" in a.stdout, a.stdout
    rp = _fleetsafe("replay", str(log))
    assert rp.returncode == 0 and "0 different" in rp.stdout, rp.stdout
