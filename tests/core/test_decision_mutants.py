"""Found by mutation testing (issue 19, item 7, fifth session): a decision spelled out
(`supervisor/core/decision.py`), field by field and reason by reason, on batches built by hand.

The decisions the core makes in the other tests reach `reason`, `row` and `to_dict` through
whole scenes, and mostly check the binding and the caps; these pin what a row says: every
binding's reason in words, who it names (the person, the stale source, "anywhere"), every
field of `Decision` and of its dictionary, the stop and the closing person.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from supervisor.core.decision import Decision, DecisionBatch
from supervisor.core.reasons import Binding, Flag

NOW_NS = 1_700_000_000_000_000_000
INF = math.inf
FORCE_REASON = "contact-force cap 1.23 m/s for chest at tilt model 45°, person cam-b/p1 at 2.35 m"


def _batch(**kw: Any) -> DecisionBatch:
    """Two drones: d0 bound by the contact-force cap for the chest, person cam-b/p1 at
    2.35 m, the second by the platform, with a zone; override any field by name."""
    fields: dict[str, Any] = {
        "now_ns": NOW_NS,
        "drone_ids": ("d0", "d1"),
        "cap_mps": np.array([1.234, 8.0]),
        "binding": np.array([int(Binding.FORCE), int(Binding.PLATFORM)]),
        "flags": np.array([int(Flag.SOURCE_STALE | Flag.ZONE_OVERRIDE), 0]),
        "platform_cap_mps": np.array([8.0, 8.0]),
        "zone_cap_mps": np.array([INF, 9.0]),
        "force_cap_mps": np.array([1.234, INF]),
        "separation_cap_mps": np.array([2.5, INF]),
        "limited_velocity_mps": np.array([[0.5, 0.25, -0.125], [8.0, 0.0, 0.0]]),
        "limited_yaw_rate_rps": np.array([0.3, -0.1]),
        "command_velocity_mps": np.array([[3.0, 1.5, -0.75], [9.0, 0.0, 0.0]]),
        "command_stamp_ns": np.array([NOW_NS - 5, NOW_NS - 6]),
        "pose_stamp_ns": np.array([NOW_NS - 7, NOW_NS - 8]),
        "nearest_person": np.array([1, -1]),
        "nearest_distance_m": np.array([2.345, INF]),
        "region_index": np.array([1, 0]),
        "model_index": np.array([1, 0]),
        "impact_tilt_deg": np.array([45.0, 0.0]),
        "tilt_deg": np.array([12.5, 0.5]),
        "zone_index": np.array([-1, 1]),
        "stale_source": np.array([-1, -1]),
        "person_ids": ("p0", "p1"),
        "person_sources": ("cam-a", "cam-b"),
        "source_ids": ("cam-a", "cam-b"),
        "region_ids": ("face", "chest"),
        "zone_ids": ("hall", "nofly"),
        "invalid_reason": (None, None),
    }
    fields.update(kw)
    return DecisionBatch(**fields)


def _with(b: DecisionBatch, row: int, **kw: Any) -> DecisionBatch:
    """b with row `row` of the named array fields set."""
    out = dict(b.__dict__)
    for name, value in kw.items():
        a = getattr(b, name).copy()
        a[row] = value
        out[name] = a
    return DecisionBatch(**out)


def test_the_force_and_separation_reasons_name_the_person() -> None:
    b = _batch()
    assert b.reason(0) == FORCE_REASON
    s = _with(b, 0, binding=int(Binding.SEPARATION), impact_tilt_deg=22.5)
    assert s.reason(0) == (
        "separation cap 1.23 m/s for chest at tilt model 22.5°, person cam-b/p1 at 2.35 m"
    )


def test_a_stale_source_is_named_where_no_person_is_nearer() -> None:
    b = _with(_batch(), 0, stale_source=1, nearest_person=-1, nearest_distance_m=0.0)
    want = ", source cam-b stale: person assumed anywhere it covers"
    assert b.reason(0).endswith("tilt model 45°" + want)
    # a person seen, but the stale source puts one at the drone: the source is named
    b = _with(_batch(), 0, stale_source=0, nearest_distance_m=0.0)
    assert b.reason(0).endswith(", source cam-a stale: person assumed anywhere it covers")
    # a person seen and kept at a distance: the person is named, not the stale source
    b = _with(_batch(), 0, stale_source=0, nearest_distance_m=0.5)
    assert b.reason(0).endswith(", person cam-b/p1 at 0.50 m")
    b = _with(_batch(), 0, stale_source=1, nearest_person=0, nearest_distance_m=0.5)
    assert b.reason(0).endswith(", person cam-a/p0 at 0.50 m")  # the first person too


def test_no_source_and_no_person_are_said() -> None:
    b = _with(_batch(), 0, nearest_person=-1, nearest_distance_m=0.0)
    assert b.reason(0).endswith("tilt model 45°, no detection source: person assumed anywhere")
    b = _with(_batch(), 0, nearest_person=-1, nearest_distance_m=INF)
    assert b.reason(0) == "contact-force cap 1.23 m/s for chest at tilt model 45°"
    b = _with(_batch(), 0, nearest_person=0, nearest_distance_m=0.0)  # a person at the drone
    assert b.reason(0).endswith(", person cam-a/p0 at 0.00 m")


def test_platform_and_zone_reasons() -> None:
    b = _batch()
    assert b.reason(1) == "platform max speed 8.00 m/s"
    z = _with(b, 1, binding=int(Binding.ZONE), cap_mps=2.5)
    assert z.reason(1) == "zone nofly limit 2.50 m/s"
    z = _with(b, 1, binding=int(Binding.ZONE), cap_mps=0.0, zone_index=0)
    assert z.reason(1) == "zone hall limit 0.00 m/s (no-fly)"


def test_the_hover_reasons() -> None:
    b = _batch(invalid_reason=(None, "quaternion norm 0"))
    assert _with(b, 1, binding=int(Binding.POSE_STALE)).reason(1) == "pose stale: hover"
    assert _with(b, 1, binding=int(Binding.COMMAND_STALE)).reason(1) == "command stale: zero sent"
    assert (
        _with(b, 1, binding=int(Binding.POSE_INVALID)).reason(1)
        == "pose_invalid: quaternion norm 0: hover"
    )
    assert (
        _with(b, 0, binding=int(Binding.INPUT_NONFINITE)).reason(0)
        == "input_nonfinite: non-finite input: hover"
    )


def test_the_stop_reasons_and_rows() -> None:
    b = _batch(stop_index=np.array([-1, 1]), stop_labels=("op/a", "op/b"))
    held = _with(b, 1, binding=int(Binding.STOP))
    assert held.reason(1) == "stop op/b: hold"
    assert held.stop_of(1) == "op/b" and held.stop_of(0) is None
    assert held.row(1).stop == "op/b" and held.row(0).stop is None
    landed = _with(b, 1, binding=int(Binding.STOP_LAND))
    assert landed.reason(1) == "stop op/b: land"
    assert _batch().stop_of(0) is None  # no stop index at all
    first = _batch(stop_index=np.array([0, -1]), stop_labels=("op/a",))
    assert first.stop_of(0) == "op/a" and first.stop_of(1) is None


def _closing_batch() -> DecisionBatch:
    return _with(
        _batch(
            separation_model=("closing", "speed"),
            closing_person=np.array([0, -1]),
            closing_cap_mps=np.array([0.75, INF]),
        ),
        0,
        binding=int(Binding.CLOSING),
    )


def test_the_closing_reason_names_the_person_and_both_caps() -> None:
    b = _closing_batch()
    assert b.reason(0) == (
        "closing-speed cap 0.75 m/s towards person cam-a/p0: the command's component towards "
        "them limited, the rest kept (speed cap 1.23 m/s)"
    )
    assert b.closing_of(0) == (0, 0.75) and b.closing_of(1) == (-1, INF)
    nobody = _with(b, 0, closing_person=-1)
    assert nobody.reason(0).startswith("closing-speed cap 0.75 m/s towards person a person:")
    assert _batch().closing_of(0) == (-1, INF)
    assert _batch(closing_person=np.array([0, 0])).closing_of(0) == (-1, INF)  # no caps: none
    assert _batch(closing_cap_mps=np.array([1.0, 1.0])).closing_of(0) == (-1, INF)


def test_a_row_spelled_out_field_by_field() -> None:
    d = _batch().row(0)
    assert d == Decision(
        drone_id="d0",
        now_ns=NOW_NS,
        cap_mps=1.234,
        binding="force",
        reason=FORCE_REASON,
        platform_cap_mps=8.0,
        zone_cap_mps=INF,
        force_cap_mps=1.234,
        separation_cap_mps=2.5,
        limited_velocity_mps=(0.5, 0.25, -0.125),
        limited_yaw_rate_rps=0.3,
        command_velocity_mps=(3.0, 1.5, -0.75),
        command_stamp_ns=NOW_NS - 5,
        pose_stamp_ns=NOW_NS - 7,
        nearest_person_id="p1",
        nearest_source_id="cam-b",
        nearest_distance_m=2.345,
        body_region="chest",
        impact_tilt_deg=45.0,
        tilt_deg=12.5,
        zone_id=None,
        stale_source_id=None,
        flags=("source_stale", "zone_override"),
        stop=None,
        separation_model="speed",
        closing_person_id=None,
        closing_source_id=None,
        closing_cap_mps=None,
    )
    for name in ("cap_mps", "limited_yaw_rate_rps", "nearest_distance_m", "tilt_deg"):
        assert type(getattr(d, name)) is float, name
    assert all(type(v) is float for v in d.limited_velocity_mps + d.command_velocity_mps)
    assert type(d.command_stamp_ns) is int and type(d.pose_stamp_ns) is int


def test_the_second_row_names_its_zone_and_stale_source_and_no_person() -> None:
    d = _with(_batch(), 1, stale_source=1).row(1)
    assert (d.drone_id, d.binding, d.body_region, d.zone_id) == ("d1", "platform", "face", "nofly")
    assert d.nearest_person_id is None and d.nearest_source_id is None
    assert d.stale_source_id == "cam-b" and d.flags == ()
    assert d.limited_velocity_mps == (8.0, 0.0, 0.0) and d.command_velocity_mps == (9.0, 0.0, 0.0)
    assert d.zone_cap_mps == 9.0 and d.limited_yaw_rate_rps == -0.1
    assert _with(_batch(), 1, zone_index=0).row(1).zone_id == "hall"
    assert _with(_batch(), 0, stale_source=0).row(0).stale_source_id == "cam-a"
    d = _with(_batch(), 0, nearest_person=0).row(0)  # the first person of the snapshot
    assert (d.nearest_person_id, d.nearest_source_id) == ("p0", "cam-a")


def test_a_closing_row_and_its_dictionary() -> None:
    b = _closing_batch()
    d = b.row(0)
    assert (d.separation_model, d.closing_person_id, d.closing_source_id, d.closing_cap_mps) == (
        "closing",
        "p0",
        "cam-a",
        0.75,
    )
    assert d.to_dict()["closing"] == {"source": "cam-a", "id": "p0", "cap_mps": 0.75}
    e = b.row(1)
    assert (e.separation_model, e.closing_person_id, e.closing_source_id, e.closing_cap_mps) == (
        "speed",
        None,
        None,
        None,
    )
    assert b.separation_of(0) == "closing" and b.separation_of(1) == "speed"
    assert _batch(separation_model="closing").separation_of(1) == "closing"


def test_the_dictionary_of_a_row() -> None:
    b = _batch(stop_index=np.array([0, -1]), stop_labels=("op/a",))
    assert b.row(0).to_dict() == {
        "drone_id": "d0",
        "stamp_ns": NOW_NS,
        "cap_mps": 1.234,
        "binding": "force",
        "reason": FORCE_REASON,
        "caps_mps": {"platform": 8.0, "zone": INF, "force": 1.234, "separation": 2.5},
        "nearest_person": {"source": "cam-b", "id": "p1", "distance_m": 2.345},
        "body_region": "chest",
        "impact_tilt_deg": 45.0,
        "tilt_deg": 12.5,
        "zone": None,
        "stale_source": None,
        "flags": ["source_stale", "zone_override"],
        "stop": "op/a",
        "separation_model": "speed",
        "closing": None,
    }
    d = _with(b, 1, stale_source=0).row(1).to_dict()
    assert d["nearest_person"] is None and d["zone"] == "nofly" and d["stale_source"] == "cam-a"
    assert d["caps_mps"] == {"platform": 8.0, "zone": 9.0, "force": INF, "separation": INF}


def test_rows_are_every_row_in_order() -> None:
    b = _batch()
    assert len(b) == 2
    assert b.rows() == [b.row(0), b.row(1)]
    assert [r.drone_id for r in b.rows()] == ["d0", "d1"]
    assert len(_batch(drone_ids=("d0",))) == 1


@pytest.mark.parametrize(("cap", "words"), [(0.004, "0.00"), (0.006, "0.01"), (12.345, "12.35")])
def test_caps_are_given_to_two_decimals(cap: float, words: str) -> None:
    b = _with(_batch(), 1, cap_mps=cap)
    assert b.reason(1) == f"platform max speed {words} m/s"
    assert b.row(1).cap_mps == cap  # the number itself is not rounded
