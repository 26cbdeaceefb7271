"""The service's fast encoders agree with the core's `Decision.to_dict` and the envelope."""

from __future__ import annotations

import json
import math
import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from profiles import loading
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.reasons import Binding
from supervisor.core.state import DetectionState, FleetState, Source
from supervisor.service import outputs
from supervisor.service.caps_body import caps_body
from supervisor.service.outputs import _CAPS_JSON, _caps_payload, _unsigned_limited
from supervisor.shim import envelope
from tests.core.test_decision_lists import _batches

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
        "a",
        "sup",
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


_floats = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from([0.0, -0.0, 5e-324])
_ids = st.from_regex(r"\A[A-Za-z0-9_\-.]{1,64}\Z")


def _ours_and_sealed(
    drone: str, sid: str, seq: int, stamps: tuple[int, int], vel: tuple[float, float, float],
    yaw: float, cap: float, binding: str, reason: str,
) -> tuple[bytes, bytes]:  # fmt: skip
    """`_unsigned_limited` of these values, and `envelope.seal` of the same fields."""
    fields = {
        "drone_id": drone, "supervisor_id": sid, "seq": seq, "stamp_ns": stamps[0],
        "cmd_stamp_ns": stamps[1], "velocity_mps": list(vel), "yaw_rate_rps": yaw,
        "cap_mps": cap, "binding": binding, "reason": reason,
    }  # fmt: skip
    ours = _unsigned_limited(
        drone, sid, seq, stamps[0], stamps[1], list(vel), yaw, cap, binding, reason
    )
    return ours, envelope.seal(fields, None)


def _limited_args(floats: st.SearchStrategy[float]) -> st.SearchStrategy[tuple[Any, ...]]:
    """`_ours_and_sealed`'s arguments, its float members drawn from `floats`."""
    stamp = st.integers(0, 2**63)
    return st.tuples(
        _ids, _ids, stamp, st.tuples(stamp, stamp), st.tuples(floats, floats, floats), floats,
        floats, st.sampled_from([b.label for b in Binding]), st.text(),
    )  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(args=_limited_args(_floats))
def test_unsigned_limited_equals_the_canonical_form_over_random_inputs(
    args: tuple[Any, ...],
) -> None:
    """The template encoder against `envelope.seal` (json.dumps, sorted, ensure_ascii=False)."""
    ours, sealed = _ours_and_sealed(*args)
    assert ours == sealed


# floats Python writes without an exponent (0, or 1e-4 <= |x| < 1e16): msgspec writes them
_plain = st.sampled_from([0.0, -0.0, 1e-4, -1e-4, 9999999999999998.0]) | st.floats(
    1e-4, 9.999999999999998e15
).flatmap(lambda x: st.sampled_from([x, -x]))


@settings(max_examples=300, deadline=None)
@given(args=_limited_args(_plain))
def test_the_msgspec_path_writes_the_canonical_form_for_every_float_without_an_exponent(
    args: tuple[Any, ...],
) -> None:
    """Served commands' values take the msgspec encoder (checked: it is the one called), and
    it writes what `envelope.seal` writes, strings escaped and floats spelled alike."""
    calls: list[object] = []
    real = outputs._ENCODE
    with pytest.MonkeyPatch.context() as m:
        m.setattr(outputs, "_ENCODE", lambda obj: calls.append(obj) or real(obj))
        ours, sealed = _ours_and_sealed(*args)
    assert len(calls) == 1
    assert ours == sealed


def test_caps_encoder_equals_json_dumps(batch: DecisionBatch) -> None:
    for k in range(len(batch)):
        body = caps_body(batch, k, "sup", 7)
        assert _CAPS_JSON(body) == json.dumps(body, separators=(",", ":"), allow_nan=False)


@pytest.mark.parametrize(
    "x", [1e16, -1e16, 1.5e16, 9.999999999999999e-5, -9.999999999999999e-5, 5e-324, 1e-300, 1e300]
)
def test_a_float_python_writes_with_an_exponent_takes_the_f_string(x: float) -> None:
    """At the edges of the msgspec path, in every float member: Python's spelling."""
    for where in range(5):
        vals = [0.5, -0.5, 0.0, 0.25, 1.0]
        vals[where] = x
        vel = (vals[0], vals[1], vals[2])
        ours, sealed = _ours_and_sealed("d", "s", 1, (2, 3), vel, vals[3], vals[4], "force", "r")
        assert ours == sealed
        assert repr(x).encode() in ours


def _bits(obj: object) -> object:
    """A JSON value with every float as its 64 bits: equal only if each float is the same
    double, -0.0 and 0.0 apart."""
    if isinstance(obj, float):
        return ("f", struct.pack("<d", obj))
    if isinstance(obj, dict):
        return {k: _bits(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_bits(v) for v in obj]
    return obj


def _payload_or_error(encode: Any, body: dict[str, Any]) -> object:
    try:
        return _bits(json.loads(encode(body)))
    except ValueError as e:
        return f"ValueError: {e}"


@settings(max_examples=400, deadline=None)
@given(b=_batches())
def test_caps_payload_holds_the_json_modules_values_bit_for_bit(b: DecisionBatch) -> None:
    """Any binding, person, source, zone, stop and closing person, with odd floats (-0.0,
    subnormal-small, exponents both ways, infinities): the same members in the same order and
    the same doubles as `json.dumps` of the body, and an infinite cap_mps refused alike."""
    lists = b.lists()
    for i in range(len(b)):
        body = caps_body(b, i, "sup", 9, lists)
        ours = _payload_or_error(_caps_payload, body)
        assert ours == _payload_or_error(_CAPS_JSON, body)
        if not isinstance(ours, str):
            assert list(json.loads(_caps_payload(body))) == list(body)


def test_caps_payload_takes_msgspec_and_writes_utf8(batch: DecisionBatch) -> None:
    """A served caps message takes the msgspec encoder (checked: it is the one called); its
    reason's degree sign is UTF-8, as in the signed caps' canonical form."""
    calls: list[object] = []
    real = outputs._ENCODE
    with pytest.MonkeyPatch.context() as m:
        m.setattr(outputs, "_ENCODE", lambda obj: calls.append(obj) or real(obj))
        payloads = [_caps_payload(caps_body(batch, k, "sup", 7)) for k in range(len(batch))]
    assert len(calls) == len(batch)
    assert any("°".encode() in p for p in payloads)
    assert all(json.loads(p) == json.loads(_CAPS_JSON(caps_body(batch, k, "sup", 7)))
               for k, p in enumerate(payloads))  # fmt: skip
