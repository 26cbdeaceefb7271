"""`new_pose` and `new_command` build the values their classes' constructors build."""

from __future__ import annotations

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.core.inputs import Pose, VelocityCommand, new_command, new_pose

floats = st.floats(allow_nan=True, allow_infinity=True)
vec3 = st.tuples(floats, floats, floats)
ids = st.text(min_size=1, max_size=12)
stamps = st.integers(min_value=-(2**63), max_value=2**63 - 1)


def _same(a: object, b: object) -> bool:
    """Equal field by field, NaN equal to NaN, and of the same class."""
    if type(a) is not type(b):
        return False
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, tuple):
            if len(x) != len(y) or any(
                not (u == v or (math.isnan(u) and math.isnan(v))) for u, v in zip(x, y, strict=True)
            ):
                return False
        elif x != y and not (isinstance(x, float) and math.isnan(x) and math.isnan(y)):
            return False
    return True


@settings(max_examples=300, deadline=None)
@given(ids, stamps, vec3, st.tuples(floats, floats, floats, floats), vec3)
def test_new_pose_is_the_constructors_pose(d, t, p, q, v) -> None:
    assert _same(new_pose(d, t, p, q, v), Pose(d, t, p, q, v))


@settings(max_examples=300, deadline=None)
@given(ids, stamps, vec3, floats)
def test_new_command_is_the_constructors_command(d, t, v, yaw) -> None:
    built = new_command(d, t, v, yaw)
    assert _same(built, VelocityCommand(d, t, v, yaw))
    assert hash(built) == hash(VelocityCommand(d, t, v, yaw))


def test_built_values_stay_frozen() -> None:
    cmd = new_command("d1", 1, (0.0, 0.0, 0.0), 0.0)
    pose = new_pose("d1", 1, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for value, name in ((cmd, "stamp_ns"), (pose, "position_m")):
        try:
            setattr(value, name, 2)
        except dataclasses.FrozenInstanceError:
            continue
        raise AssertionError(f"{type(value).__name__}.{name} could be set")
