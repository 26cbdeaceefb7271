"""Every expectation kind passes on one purpose-built scenario and fails on another."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from replay.scenarios import simulate
from replay.scenarios.model import Scenario
from replay.scenarios.runner import run_scenario
from tests.scenarios.builders import BASE, expect, scenario

CLEAN = scenario(pose_dropouts=[], sources=[{"id": "cam"}])


def _run(doc: dict[str, Any], base: Path | None = None, record: Path | None = None) -> Any:
    return run_scenario(Scenario.model_validate(doc), base, record)


def _one(doc: dict[str, Any], base: Path | None = None) -> Any:
    (outcome,) = _run(doc, base).outcomes
    return outcome


@pytest.mark.parametrize(
    ("doc", "passes"),
    [
        (expect(BASE, {"check": "force_limit"}), True),
        (expect(BASE, {"check": "force_limit", "max_fraction": 0.5}), False),
        (expect(BASE, {"check": "force_limit", "regions": ["no_such_region"]}), False),
        (expect(BASE, {"check": "hover_after_stale_pose"}), True),
        # decided at 10 Hz, watched at 50 Hz: the hover comes up to 100 ms late
        (
            expect(
                scenario(rate_hz=10.0, timeouts={"pose_s": 0.25}),
                {"check": "hover_after_stale_pose"},
            ),
            False,
        ),
        (expect(scenario(pose_dropouts=[]), {"check": "hover_after_stale_pose"}), False),
        (expect(BASE, {"check": "force_cap_after_source_silent", "source": "cam"}), True),
        (
            expect(
                BASE, {"check": "force_cap_after_source_silent", "source": "cam", "within_s": 0.2}
            ),
            False,
        ),
        (expect(BASE, {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.5}), True),
        (expect(BASE, {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.0}), False),
        (
            expect(BASE, {"check": "zone_speed", "zone": "packing-station", "max_mps": 0.0}),
            False,
        ),  # fmt: skip  (no drone goes there: nothing judged)
        (expect(BASE, {"check": "throughput_ratio", "min_ratio": 0.3}), True),
        (expect(BASE, {"check": "throughput_ratio", "min_ratio": 0.99}), False),
        (expect(BASE, {"check": "cap_respected"}), True),
        (expect(CLEAN, {"check": "audit_verdict"}), True),
        (expect(BASE, {"check": "audit_verdict", "verdicts": ["PASS", "WARN"]}), True),
        (expect(BASE, {"check": "audit_verdict"}), False),  # WARN: the faults leave gaps
        (expect(BASE, {"check": "audit_verdict", "verdicts": ["FAIL"]}), False),
    ],
)
def test_kind(doc: dict[str, Any], passes: bool) -> None:
    outcome = _one(doc)
    assert outcome.passed is passes, outcome.message
    if not passes:
        assert "FAILED" in outcome.message and outcome.threshold in outcome.message


def test_failure_names_drone_time_value_and_threshold() -> None:
    o = _one(expect(BASE, {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.0}))
    assert not o.passed
    assert "d-00 at t=" in o.message and "<= 1 m/s" in o.message and "m/s against" in o.message


@pytest.fixture
def faulty_core(monkeypatch: pytest.MonkeyPatch) -> None:
    """A core that sends twice its limited command: what `cap_respected` is for."""
    decide = simulate.decide

    def doubled(*args: Any, **kwargs: Any) -> Any:
        b = decide(*args, **kwargs)
        return dataclasses.replace(b, limited_velocity_mps=b.limited_velocity_mps * 2.0)

    monkeypatch.setattr(simulate, "decide", doubled)


def test_cap_respected_fails_on_a_core_over_its_cap(faulty_core: None) -> None:
    o = _one(expect(BASE, {"check": "cap_respected"}))
    assert not o.passed and "above their cap" in o.message


def test_audit_verdict_fails_on_a_core_over_its_cap(faulty_core: None) -> None:
    o = _one(expect(CLEAN, {"check": "audit_verdict"}))
    assert not o.passed and o.value == "FAIL" and "over cap" in o.detail


def test_logged_decisions_judged_as_recorded(faulty_core: None, tmp_path: Path) -> None:
    """A log of a faulty core: judged as logged it fails; re-decided by today's core it passes."""
    out = _run(expect(BASE), record=tmp_path / "rec")
    (log,) = out.logs
    for decisions, passes in (("logged", False), ("recomputed", True)):
        doc = {
            "format": "fleetsafe-scenario/1",
            "name": "from-log",
            "log": {"paths": [str(log)], "decisions": decisions},
            "expect": [{"check": "cap_respected"}],
        }
        assert _one(doc, tmp_path).passed is passes


def test_identical_to_golden(tmp_path: Path) -> None:
    golden = _run(expect(BASE), record=tmp_path / "golden").logs[0]
    other = _run(expect(scenario(policy="default")), record=tmp_path / "other").logs[0]
    same = _one(expect(BASE, {"check": "identical_to_golden", "golden": str(golden)}))
    assert same.passed, same.message
    rel = other.relative_to(tmp_path)
    diff = _one(expect(BASE, {"check": "identical_to_golden", "golden": str(rel)}), tmp_path)
    assert not diff.passed and "differing rows" in diff.value and "first: d-0" in diff.detail


def test_log_source_expectations_match_the_generated_run(tmp_path: Path) -> None:
    """A recorded scenario re-decided from its log meets the same checks with the same values."""
    checks = [
        {"check": "hover_after_stale_pose"},
        {"check": "force_cap_after_source_silent", "source": "cam"},
        {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.5},
        {"check": "force_limit"},
    ]
    gen = _run(expect(BASE, *checks), record=tmp_path)
    doc = {
        "format": "fleetsafe-scenario/1",
        "name": "again",
        "log": {"paths": gen.logs},
        "expect": checks,
    }
    doc["log"]["paths"] = [str(p) for p in gen.logs]
    again = _run(doc)
    assert [o.value for o in again.outcomes] == [o.value for o in gen.outcomes]
    assert all(o.passed for o in again.outcomes)


def test_extra_zone_limits_and_its_log_audits(tmp_path: Path) -> None:
    """A zone added by the scenario limits speed there, and the log (its policy attached as
    JSON, the one in force) audits PASS."""
    zone = {
        "id": "slow-bay",
        "polygon_xy_m": [[14.0, 0.0], [20.0, 0.0], [20.0, 16.0], [14.0, 16.0]],
        "speed_limit_mps": 0.5,
    }
    doc = expect(
        scenario(zones=[zone], pose_dropouts=[], sources=[{"id": "cam"}], people=[]),
        {"check": "zone_speed", "zone": "slow-bay", "max_mps": 0.5, "min_rows": 50},
        {"check": "zone_speed", "zone": "slow-bay", "max_mps": 0.4},
        {"check": "audit_verdict"},
    )
    ok, tight, audit = _run(doc).outcomes
    assert ok.passed, ok.message
    assert not tight.passed and "0.500 m/s" in tight.value
    assert audit.passed, audit.message


def test_delayed_and_uncovered_sources() -> None:
    """Frames delayed past the timeout make the source stale; a drone outside a source's
    coverage is not held by its silence (only covered drones are judged)."""
    delayed = {
        "id": "cam",
        "faults": [{"kind": "delay", "start_s": 3.0, "end_s": 5.0, "delay_s": 1.0}],
    }
    o = _one(
        expect(
            scenario(sources=[delayed], pose_dropouts=[]),
            {"check": "force_cap_after_source_silent", "source": "cam"},
        )
    )
    assert o.passed and "1 silence" in o.detail, o.message
    corner = {
        "id": "corner",
        "coverage_xy_m": [[0.0, 8.0], [40.0, 8.0], [40.0, 16.0], [0.0, 16.0]],
        "faults": [{"kind": "dropout", "start_s": 3.0, "end_s": 5.0}],
    }
    res = _run(
        expect(
            scenario(sources=[corner], pose_dropouts=[]),
            {"check": "force_cap_after_source_silent", "source": "corner"},
        )
    )
    (o,) = res.outcomes
    assert o.passed, o.message
    held = {res.series.drone_ids[int(d)] for d in res.series.drone[res.series.stale_index >= 0]}
    assert "d-00" not in held and "d-02" in held  # y 1.5 outside, y 9.5 inside
