"""A batch spelled out from its `lists()` says exactly what it says from its arrays.

The service's outputs read a batch's rows from Python lists (`DecisionBatch.lists`, for speed);
reports, replay and the log read them from the arrays. Every reason, stop, closing person and
caps body must come out the same, value and type, whichever way it was read.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding
from supervisor.service.caps_body import caps_body
from supervisor.service.outputs import _CAPS_JSON
from tests.core.test_decision_mutants import _batch

_distances = st.sampled_from([0.0, -0.0, 0.004999, 0.005, 2.345, 1e9, float("inf")])
_caps = st.sampled_from([0.0, 0.004, 0.005, 1.234, 1.235, 8.0, 1e-300, float("inf")])
_tilts = st.sampled_from([0.0, 22.5, 45.0, 1e-7, 123456789.0])


@st.composite
def _batches(draw: st.DrawFn) -> DecisionBatch:
    """Two rows with any binding, person, source, zone, stop and closing person."""
    row = st.fixed_dictionaries(
        {
            "binding": st.sampled_from([int(b) for b in Binding]),
            "cap_mps": _caps,
            "nearest_person": st.sampled_from([-1, 0, 1]),
            "nearest_distance_m": _distances,
            "stale_source": st.sampled_from([-1, 0, 1]),
            "zone_index": st.sampled_from([-1, 0, 1]),
            "region_index": st.sampled_from([0, 1]),
            "impact_tilt_deg": _tilts,
            "tilt_deg": _tilts,
            "flags": st.integers(0, 511),
            "stop": st.sampled_from([-1, 0, 1]),
            "closing_person": st.sampled_from([-1, 0, 1]),
            "closing_cap_mps": _caps,
        }
    )
    rows = [draw(row), draw(row)]
    fields: dict[str, Any] = {
        name: np.array([r[name] for r in rows])
        for name in rows[0]
        if name not in ("stop", "closing_person", "closing_cap_mps")
    }
    if draw(st.booleans()):
        fields["stop_index"] = np.array([r["stop"] for r in rows])
        fields["stop_labels"] = ("op/a (hold fleet, by a)", "op/b")
    if draw(st.booleans()):
        fields["separation_model"] = draw(st.sampled_from(["closing", ("closing", "speed")]))
        fields["closing_person"] = np.array([r["closing_person"] for r in rows])
        fields["closing_cap_mps"] = np.array([r["closing_cap_mps"] for r in rows])
    fields["invalid_reason"] = (None, draw(st.sampled_from([None, "pose rejected: x: bad"])))
    return _batch(**fields)


@settings(max_examples=400, deadline=None)
@given(b=_batches())
def test_rows_read_from_lists_equal_rows_read_from_arrays(b: DecisionBatch) -> None:
    lists = b.lists()
    for i in range(len(b)):
        assert b.reason(i, lists) == b.reason(i)
        assert b.stop_of(i, lists) == b.stop_of(i)
        p, cap = b.closing_of(i, lists)
        assert (p, cap) == b.closing_of(i)
        assert type(p) is int and type(cap) is float
        with_lists = caps_body(b, i, "sup", 9, lists)
        assert with_lists == caps_body(b, i, "sup", 9)
        body = json.loads(json.dumps(with_lists))  # infinities as in the arrays' body
        assert body == json.loads(json.dumps(caps_body(b, i, "sup", 9)))
        assert _wire(with_lists) == _wire(caps_body(b, i, "sup", 9))


def _wire(body: dict[str, Any]) -> str:
    """The caps payload, or the error its encoder raises (an infinite cap_mps)."""
    try:
        return _CAPS_JSON(body)
    except ValueError as e:
        return f"ValueError: {e}"
