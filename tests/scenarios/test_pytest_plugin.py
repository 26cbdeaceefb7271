"""The pytest11 plugin: `*.scenario.toml` files collected and reported, through pytester."""

from __future__ import annotations

import pytest
import tomli_w

from replay.scenarios import Scenario, run_scenario
from tests.scenarios.builders import BASE, expect

pytest_plugins = ["pytester"]


def _toml(doc: dict[str, object]) -> str:
    return tomli_w.dumps(doc)


def test_collects_and_reports_checks(pytester: pytest.Pytester) -> None:
    pytester.makefile(
        ".scenario.toml",
        hall=_toml(
            expect(
                BASE,
                {"check": "cap_respected"},
                {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.0, "name": "aisle"},
                {"check": "zone_speed", "zone": "main-aisle", "max_mps": 1.5},
            )
        ),
    )
    pytester.makefile(".scenario.toml", broken='format = "fleetsafe-scenario/1"\nname = "x"\n')
    pytester.makefile(".toml", other='not = "a scenario"\n')  # not collected
    result = pytester.runpytest("-p", "no:cacheprovider", "-v")
    result.assert_outcomes(passed=2, failed=2)
    result.stdout.fnmatch_lines(
        [
            "*broken.scenario.toml::load FAILED*",
            "*hall.scenario.toml::cap_respected PASSED*",
            "*hall.scenario.toml::aisle FAILED*",
            "*hall.scenario.toml::zone_speed PASSED*",
        ]
    )
    # the failure reads like an assertion: check, drone, time, value against threshold
    result.stdout.fnmatch_lines(["*aisle: FAILED: *m/s against <= 1 m/s; fastest of * d-0? at t=*"])
    result.stdout.fnmatch_lines(["*broken.scenario.toml: drones: a generated scenario needs*"])


def test_junit_of_plugin_runs(pytester: pytest.Pytester) -> None:
    pytester.makefile(".scenario.toml", hall=_toml(expect(BASE, {"check": "cap_respected"})))
    result = pytester.runpytest("-p", "no:cacheprovider", "--junitxml=out.xml")
    result.assert_outcomes(passed=1)
    assert 'name="cap_respected"' in (pytester.path / "out.xml").read_text()


def test_python_api_asserts_on_the_decision_series() -> None:
    sc = Scenario.build(
        name="api",
        duration_s=4.0,
        policy="warehouse-altitude",
        drones=[{"id": "d", "start_m": [8.0, 1.5, 1.3], "waypoints_m": [[28.0, 1.5, 1.3]]}],
        sources=[{"id": "cam"}],
        pose_dropouts=[{"drone": "d", "start_s": 2.0, "end_s": 2.5}],
        expect=[{"check": "cap_respected"}, {"check": "hover_after_stale_pose"}],
    )
    result = run_scenario(sc)
    result.assert_passed()
    d = result.drone("d")
    assert (d.output_mps <= d.cap_mps).all()
    assert d.binding[d.at(2.3)] == "pose_stale" and d.output_mps[d.at(2.3)] == 0.0
    assert d.binding[d.at(1.0)] == "zone" and d.cap_mps[d.at(1.0)] == 1.5  # the main aisle
    strict = run_scenario(
        sc.model_copy(
            update={
                "expect": Scenario.build(
                    name="x",
                    drones=sc.drones,
                    expect=[{"check": "throughput_ratio", "min_ratio": 1.0}],
                ).expect
            }
        )
    )
    with pytest.raises(AssertionError, match="throughput_ratio: FAILED"):
        strict.assert_passed()
