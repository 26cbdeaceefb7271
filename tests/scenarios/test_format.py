"""The scenario file format: validated, frozen, with errors naming file, field and range."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomli_w
from pydantic import ValidationError

from replay.scenarios.loading import ScenarioError, load_resolved, load_scenario
from replay.scenarios.model import Scenario
from replay.scenarios.runner import run_file
from tests.scenarios.builders import BASE, expect, scenario


def _write(tmp_path: Path, doc: dict[str, object], name: str = "s.scenario.toml") -> Path:
    path = tmp_path / name
    path.write_bytes(tomli_w.dumps(doc).encode())
    return path


def _error(tmp_path: Path, doc: dict[str, object]) -> str:
    path = _write(tmp_path, doc)
    with pytest.raises(ScenarioError) as info:
        load_resolved(path)
    text = str(info.value)
    assert text.startswith(str(path)), text
    return text


def test_loads_and_is_frozen(tmp_path: Path) -> None:
    sc = load_scenario(_write(tmp_path, expect(BASE, {"check": "cap_respected"})))
    assert sc.drone_ids() == ["d-00", "d-01", "d-02"]
    with pytest.raises(ValidationError):
        sc.seed = 4  # type: ignore[misc]


@pytest.mark.parametrize(
    ("doc", "where", "why"),
    [
        (scenario(format="fleetsafe-scenario/2"), "format", "fleetsafe-scenario/1"),
        (scenario(seeed=3), "seeed", "unknown field"),
        (scenario(duration_s=-1.0), "duration_s", "greater than 0"),
        (scenario(rate_hz=5000.0), "rate_hz", "less than or equal to 1000"),
        (
            scenario(drones=[{"id": "d", "start_m": [0.0, 0.0]}]),
            "drones[0].start_m",
            "",
        ),
        (
            scenario(
                sources=[
                    {"id": "cam", "faults": [{"kind": "freeze", "start_s": 2.0, "end_s": 1.0}]}
                ]
            ),
            "sources[0].faults[0].end_s",
            "greater than start_s",
        ),
        (
            scenario(pose_dropouts=[{"drone": "nope", "start_s": 0.0, "end_s": 1.0}]),
            "pose_dropouts[0].drone",
            "no drone 'nope'",
        ),
        (expect(BASE, {"check": "no_such_check"}), "expect[0]", "check"),
        (
            expect(BASE, {"check": "zone_speed", "zone": "main-aisle", "max_mps": -1.0}),
            "expect[0].max_mps",
            "greater than or equal to 0",
        ),
        (
            expect(BASE, {"check": "force_cap_after_source_silent", "source": "lidar"}),
            "expect[0].source",
            "no source 'lidar'",
        ),
        (scenario(log={"paths": ["x.mcap"]}), "log", "not both"),
    ],
)
def test_errors_name_file_field_and_range(
    tmp_path: Path, doc: dict[str, object], where: str, why: str
) -> None:
    text = _error(tmp_path, doc)
    assert f": {where}" in text and why in text, text


def test_profile_errors_name_the_scenario(tmp_path: Path) -> None:
    text = _error(tmp_path, scenario(policy="no-such-policy"))
    assert "no shipped file 'no-such-policy'" in text


def test_not_toml(tmp_path: Path) -> None:
    path = tmp_path / "bad.scenario.toml"
    path.write_text("format = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(path)


def test_inline_policy_is_the_project_policy_model(tmp_path: Path) -> None:
    """Any Policy field works inline: a stricter safety factor gives lower force caps."""
    doc = expect(BASE, {"check": "cap_respected"})
    strict = dict(doc, policy={"id": "strict", "safety_factor": 3.0})
    loose = dict(doc, policy={"id": "loose"})
    a = run_file(_write(tmp_path, strict, "a.scenario.toml"))
    b = run_file(_write(tmp_path, loose, "b.scenario.toml"))
    assert a.passed and b.passed
    assert a.series.force_cap_mps.max() < b.series.force_cap_mps.max()
    bad = dict(doc, policy={"id": "x", "safety_factor": 11.0})
    text = _error(tmp_path, bad)
    assert "policy.safety_factor" in text and "less than or equal to 10" in text


def test_same_seed_same_decisions_byte_for_byte(tmp_path: Path) -> None:
    """Twice the same scenario and seed: identical decision arrays and identical log records."""
    from replay.scenarios.golden import read_logged_rows
    from replay.scenarios.runner import run_scenario

    sc = Scenario.model_validate(expect(BASE, {"check": "cap_respected"}))
    one = run_scenario(sc, record_dir=tmp_path / "1")
    two = run_scenario(sc, record_dir=tmp_path / "2")
    for name in ("t_ns", "cap_mps", "binding", "limited_mps", "position_m", "force_cap_mps"):
        assert getattr(one.series, name).tobytes() == getattr(two.series, name).tobytes()
    assert read_logged_rows(one.logs) == read_logged_rows(two.logs)
    other = run_scenario(sc.model_copy(update={"seed": 4}))
    assert other.series.cap_mps.tobytes() != one.series.cap_mps.tobytes()


def test_a_policy_field_added_later_works_in_scenarios(tmp_path: Path) -> None:
    """The scenario's policy is the project's Policy model: its `separation` field (the
    closing-speed model) works inline with no change to the scenario format."""
    from replay.scenarios.runner import run_scenario

    checks = [{"check": "cap_respected"}, {"check": "force_limit"}]
    runs = {}
    for model in ("speed", "closing"):
        doc = expect(BASE, *checks)
        doc["policy"] = {"id": f"sep-{model}", "separation": model, "human_speed_mps": 1.6}
        result = run_scenario(Scenario.model_validate(doc))
        result.assert_passed()
        runs[model] = result
    assert runs["speed"].series.cap_mps.tobytes() != runs["closing"].series.cap_mps.tobytes()
