"""The service's fast encoders agree with the core's `Decision.to_dict` and the envelope."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from profiles import loading
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.service.caps_body import caps_body
from supervisor.service.outputs import _unsigned_limited
from supervisor.shim import envelope

NOW = 10**18


@pytest.fixture(scope="module")
def batch() -> DecisionBatch:
    regions = loading.load_body_regions()
    model = CapModel(
        [loading.load_airframe("cognifly-carbon")], regions, loading.load_policy("default", regions)
    )
    fleet = FleetState(["a", "b", "c"], [0, 0, 0])
    for k, d in enumerate(fleet.ids[:2]):
        fleet.apply_pose(Pose(d, NOW, (float(k), 0.0, 1.7), (1, 0, 0, 0), (0, 0, 0)), NOW)
        fleet.apply_command(VelocityCommand(d, NOW, (6.0, 1.0, 0.0), 0.1), NOW)
    det = DetectionState([Source("cam", 500_000_000), Source("silent", 500_000_000)])
    det.apply(Detections("cam", NOW, (Person("p", (2.0, 0.0, 0.0), height_m=1.8),)), NOW)
    return decide(model, fleet, det.snapshot(NOW), NOW, Timeouts())


def _null_inf(obj: object) -> object:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _null_inf(v) for k, v in obj.items()}
    return obj


def test_caps_body_equals_decision_to_dict(batch: DecisionBatch) -> None:
    for k in range(len(batch)):
        ours = caps_body(batch, k, "sup", 7)
        assert ours.pop("supervisor_id") == "sup" and ours.pop("seq") == 7
        assert ours == _null_inf(batch.row(k).to_dict())
    assert any(caps_body(batch, k, "s", 1)["flags"] for k in range(len(batch)))


def test_unsigned_limited_is_the_envelope_canonical_form(batch: DecisionBatch) -> None:
    k = 0
    v = batch.limited_velocity_mps[k]
    vel = (float(v[0]), float(v[1]), float(v[2]))
    fields = {
        "drone_id": "a",
        "supervisor_id": "sup",
        "seq": 3,
        "stamp_ns": NOW,
        "cmd_stamp_ns": NOW,
        "velocity_mps": list(vel),
        "yaw_rate_rps": 0.1,
        "cap_mps": float(batch.cap_mps[k]),
        "binding": "force",
        "reason": 'odd "quotes" and ° signs',
    }
    ours = _unsigned_limited(
        '"a"',
        '"sup"',
        3,
        NOW,
        NOW,
        vel,
        0.1,
        float(batch.cap_mps[k]),
        "force",
        fields["reason"],  # type: ignore[arg-type]
    )
    assert json.loads(ours) == fields
    assert ours == envelope.seal(fields, None)
    opened = envelope.open_envelope(ours, None, "a")
    assert isinstance(opened, envelope.LimitedCommand) and opened.seq == 3
    assert np.isclose(math.hypot(*opened.velocity_mps), min(batch.cap_mps[k], math.hypot(6, 1)))
