"""Replay-driven tests: scenario files (`fleetsafe-scenario/1`), their expectations, and the
runs that judge them (`fleetsafe test`, the pytest plugin, and this small API).

    from replay.scenarios import Scenario, run_scenario

    sc = Scenario.build(
        name="aisle",
        policy="warehouse-altitude",
        drones=[{"id": "d", "start_m": [8, 2, 1.3], "waypoints_m": [[28, 2, 1.3]]}],
        people=[{"id": "p", "path_m": [[15, 0.5], [15, 6]]}],
        sources=[{"id": "cam"}],
        expect=[{"check": "cap_respected"}],
    )
    result = run_scenario(sc)
    result.assert_passed()
    d = result.drone("d")
    assert (d.output_mps <= d.cap_mps).all()
"""

from replay.scenarios.loading import ScenarioError, load_scenario
from replay.scenarios.model import Scenario
from replay.scenarios.runner import ScenarioResult, run_file, run_scenario
from replay.scenarios.series import DroneSeries

__all__ = [
    "DroneSeries",
    "Scenario",
    "ScenarioError",
    "ScenarioResult",
    "load_scenario",
    "run_file",
    "run_scenario",
]
