"""Property tests of the core over random fleets, persons, zones and commands."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from profiles.models import AltitudeBands, Policy, Zone
from supervisor.core.reasons import Binding
from tests.core.fleet_builders import Scene, model

coord = st.floats(-30.0, 30.0, allow_nan=False)
alt = st.floats(0.0, 3.0, allow_nan=False)
vel = st.floats(-12.0, 12.0, allow_nan=False)
point = st.tuples(coord, coord, alt)
vec = st.tuples(vel, vel, vel)
unit_quat = st.tuples(
    st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)
).filter(lambda q: sum(x * x for x in q) > 0.1)

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_MODELS = {
    "plain": model(),
    "altitude": model(Policy(id="alt", region_selection=AltitudeBands(), human_speed_mps=1.6)),
    "zoned": model(
        Policy(
            id="zoned",
            zones=(
                Zone(
                    id="slow",
                    polygon_xy_m=((-10, -10), (0, -10), (0, 0), (-10, 0)),
                    speed_limit_mps=1.0,
                ),
                Zone(id="nofly", polygon_xy_m=((5, 5), (9, 5), (9, 9)), speed_limit_mps=0.0),
            ),
        )
    ),
}


def scene(kind: str, poses, commands, persons) -> Scene:
    s = Scene(_MODELS[kind], len(poses))
    for i, ((p, q), c) in enumerate(zip(poses, commands, strict=True)):
        s.pose(i, p, quat=q)
        s.command(i, c)
    s.persons(persons)
    return s


fleets = st.integers(1, 6).flatmap(
    lambda n: st.tuples(
        st.lists(st.tuples(point, unit_quat), min_size=n, max_size=n),
        st.lists(vec, min_size=n, max_size=n),
    )
)


@SETTINGS
@given(kind=st.sampled_from(sorted(_MODELS)), fleet=fleets, persons=st.lists(point, max_size=5))
def test_applied_command_never_exceeds_any_candidate_cap(kind, fleet, persons) -> None:
    poses, commands = fleet
    b = scene(kind, poses, commands, persons).decide()
    speed = np.linalg.norm(b.limited_velocity_mps, axis=1)
    fused = np.maximum(b.force_cap_mps, b.separation_cap_mps)
    assert (speed <= b.cap_mps).all()
    assert (speed <= b.platform_cap_mps).all()
    assert (speed <= b.zone_cap_mps).all()
    assert (speed <= fused).all()
    assert (b.cap_mps <= b.platform_cap_mps).all()
    assert np.isfinite(b.cap_mps).all()


@SETTINGS
@given(
    kind=st.sampled_from(sorted(_MODELS)),
    drone=point,
    person=point,
    extra_m=st.floats(0.0, 20.0),
    angle=st.floats(0.0, 2 * math.pi),
)
def test_caps_never_fall_as_distance_grows(kind, drone, person, extra_m, angle) -> None:
    level = (1.0, 0.0, 0.0, 0.0)
    near = scene(kind, [(drone, level)], [(1.0, 0.0, 0.0)], [person]).decide()
    dx, dy = person[0] - drone[0], person[1] - drone[1]
    r = math.hypot(dx, dy)
    ux, uy = (dx / r, dy / r) if r > 1e-9 else (math.cos(angle), math.sin(angle))
    further = (person[0] + ux * extra_m, person[1] + uy * extra_m, person[2])
    far = scene(kind, [(drone, level)], [(1.0, 0.0, 0.0)], [further]).decide()
    assert far.cap_mps[0] >= near.cap_mps[0] - 1e-9


@SETTINGS
@given(
    drone=point,
    person=point,
    sf=st.floats(1.0, 4.0),
    tighter=st.floats(0.0, 4.0),
    bands=st.booleans(),
)
def test_caps_never_rise_as_the_force_limit_tightens(drone, person, sf, tighter, bands) -> None:
    level = (1.0, 0.0, 0.0, 0.0)
    sel = AltitudeBands() if bands else None
    caps = []
    for factor in (sf, min(sf + tighter, 10.0)):
        kw = {"region_selection": sel} if sel else {}
        m = model(Policy(id="sf", safety_factor=factor, **kw))
        s = Scene(m, 1)
        s.pose(0, drone, quat=level)
        s.command(0, (9.0, 0.0, 0.0))
        s.persons([person])
        caps.append(float(s.decide().cap_mps[0]))
    assert caps[1] <= caps[0] + 1e-9


bad = st.sampled_from([math.nan, math.inf, -math.inf])


@SETTINGS
@given(
    fleet=fleets,
    where=st.sampled_from(["position", "orientation", "velocity", "command", "yaw", "person"]),
    value=bad,
    col=st.integers(0, 2),
)
def test_non_finite_anywhere_gives_zero_speed_with_reason(fleet, where, value, col) -> None:
    poses, commands = fleet
    s = scene("plain", poses, commands, [(1.0, 1.0, 0.0)])
    arrays = {
        "position": s.fleet.position_m,
        "orientation": s.fleet.orientation_wxyz,
        "velocity": s.fleet.velocity_mps,
        "command": s.fleet.cmd_velocity_mps,
    }
    if where in arrays:
        arrays[where][0, col] = value
    elif where == "yaw":
        s.fleet.cmd_yaw_rate_rps[0] = value
    else:
        s.persons([(value, 0.0, 0.0)])
    b = s.decide()
    assert np.isfinite(b.limited_velocity_mps).all()
    assert np.isfinite(b.limited_yaw_rate_rps).all()
    assert not np.isnan(b.cap_mps).any()
    assert not b.limited_velocity_mps[0].any()
    assert b.limited_yaw_rate_rps[0] == 0.0
    assert Binding(int(b.binding[0])).hovers
    assert b.reason(0)
