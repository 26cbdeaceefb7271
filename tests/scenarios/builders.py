"""Scenario documents for the tests: a small warehouse run, with its faults, as a dict."""

from __future__ import annotations

import copy
from typing import Any

BASE: dict[str, Any] = {
    "format": "fleetsafe-scenario/1",
    "name": "small-hall",
    "seed": 3,
    "duration_s": 8.0,
    "policy": "warehouse-altitude",
    "drones": [
        {
            "id": "d",
            "count": 3,
            "start_m": [8.0, 1.5, 1.3],
            "waypoints_m": [[28.0, 1.5, 1.3]],
            "spacing_m": [0.0, 4.0, 0.0],
            "cruise_mps": 4.0,
        }
    ],
    "people": [{"id": "p0", "path_m": [[15.0, 2.0], [15.0, 12.0]], "speed_mps": 1.0}],
    "sources": [
        {
            "id": "cam",
            "rate_hz": 10.0,
            "faults": [{"kind": "dropout", "start_s": 5.0, "end_s": 6.0}],
        }
    ],
    "pose_dropouts": [{"drone": "d-01", "start_s": 3.0, "end_s": 3.5}],
}


def scenario(**changes: Any) -> dict[str, Any]:
    doc = copy.deepcopy(BASE)
    doc.update(changes)
    return doc


def expect(doc: dict[str, Any], *checks: dict[str, Any]) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    doc["expect"] = list(checks)
    return doc
