"""Scenario tests of `decide`: what binds, and that every bad input is answered conservatively."""

from __future__ import annotations

import math

import numpy as np
import pytest

from profiles.models import AltitudeBands, FixedRegion, Policy, PolicyOverrides, Zone
from profiles.physics import force_cap
from supervisor.core.reasons import Binding, Flag
from supervisor.core.state import Source
from tests.core.fleet_builders import NOW_NS, Scene, airframe, model, regions

MS = 1_000_000


def near_far_scene(policy: Policy | None = None) -> Scene:
    s = Scene(model(policy), 2)
    s.pose(0, (0.0, 0.0, 1.2))
    s.pose(1, (40.0, 0.0, 1.2))
    s.command(0, (8.0, 0.0, 0.0))
    s.command(1, (8.0, 0.0, 0.0))
    s.persons([(1.0, 0.0, 0.0)])
    return s


def test_far_from_people_the_platform_binds_and_near_them_the_force_cap() -> None:
    b = near_far_scene().decide()
    assert Binding(b.binding[1]) == Binding.PLATFORM
    assert b.cap_mps[1] == pytest.approx(8.0)
    assert np.linalg.norm(b.limited_velocity_mps[1]) == pytest.approx(8.0)
    assert Binding(b.binding[0]) == Binding.FORCE
    chest = regions().regions[1]
    expected = force_cap(airframe().impact_models[0], airframe(), chest, Policy(id="test"))
    assert b.cap_mps[0] == pytest.approx(expected.speed_mps)
    row = b.row(0)
    assert row.body_region == "chest" and row.nearest_person_id == "p0"
    assert "contact-force cap" in row.reason and "cam/p0" in row.reason


def test_separation_binds_on_approach() -> None:
    s = near_far_scene()
    s.pose(0, (0.0, 0.0, 1.2))
    s.persons([(6.0, 0.0, 0.0)])
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.SEPARATION
    assert b.force_cap_mps[0] < b.cap_mps[0] < 8.0


def test_direction_is_kept_when_saturating() -> None:
    s = near_far_scene()
    s.command(0, (3.0, 4.0, 0.0), yaw=0.3)
    b = s.decide()
    out = b.limited_velocity_mps[0]
    assert np.linalg.norm(out) <= b.cap_mps[0]
    assert out[0] / out[1] == pytest.approx(0.75)
    assert b.limited_yaw_rate_rps[0] == pytest.approx(0.3)


def test_stale_pose_hovers_with_reason() -> None:
    s = near_far_scene()
    b = s.decide(NOW_NS + s.timeouts.pose_ns + 1)
    assert all(Binding(x) == Binding.POSE_STALE for x in b.binding)
    assert not b.limited_velocity_mps.any()
    assert b.cap_mps.max() == 0.0
    assert "pose stale" in b.reason(0)


def test_pose_never_received_is_stale() -> None:
    s = Scene(model(), 1)
    s.command(0, (1.0, 0.0, 0.0))
    s.persons([])
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.POSE_STALE


def test_stale_command_is_not_forwarded() -> None:
    s = near_far_scene()
    later = NOW_NS + s.timeouts.command_ns + 1
    s.pose(1, (40.0, 0.0, 1.2), stamp_ns=later)
    s.persons([(1.0, 0.0, 0.0)], stamp_ns=later)
    b = s.decide(later)
    assert Binding(b.binding[1]) == Binding.COMMAND_STALE
    assert not b.limited_velocity_mps[1].any()


def test_silent_source_gives_the_force_cap_never_no_limit() -> None:
    s = near_far_scene()
    later = NOW_NS + 600 * MS  # past the camera's 500 ms timeout
    for i, x in enumerate((0.0, 40.0)):
        s.pose(i, (x, 0.0, 1.2), stamp_ns=later)
        s.command(i, (8.0, 0.0, 0.0), stamp_ns=later)
    b = s.decide(later)
    assert (b.binding == Binding.FORCE).all()
    assert b.cap_mps[1] == pytest.approx(b.force_cap_mps[1])
    assert b.flags[1] & Flag.SOURCE_STALE
    assert "source cam stale" in b.reason(1)


def test_stale_source_only_affects_what_it_covers() -> None:
    west = ((-50.0, -50.0), (10.0, -50.0), (10.0, 50.0), (-50.0, 50.0))
    s = Scene(model(), 2, [Source("west", 500 * MS, west), Source("east", 500 * MS)])
    s.pose(0, (0.0, 0.0, 1.2))
    s.pose(1, (40.0, 0.0, 1.2))
    s.command(0, (8.0, 0.0, 0.0))
    s.command(1, (8.0, 0.0, 0.0))
    s.persons([], source="east")
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.FORCE and b.row(0).stale_source_id == "west"
    assert Binding(b.binding[1]) == Binding.PLATFORM


def test_no_sources_configured_means_person_anywhere() -> None:
    s = Scene(model(), 1, sources=[])
    s.pose(0, (0.0, 0.0, 1.2))
    s.command(0, (8.0, 0.0, 0.0))
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.FORCE and b.flags[0] & Flag.NO_SOURCES


def test_unconfigured_source_adds_persons_but_its_silence_does_not_count() -> None:
    s = near_far_scene()
    s.persons([(41.0, 0.0, 0.0)], source="drone-7-camera")
    b = s.decide()
    assert Binding(b.binding[1]) == Binding.FORCE
    later = NOW_NS + 600 * MS  # the auxiliary source's frame has expired (500 ms)
    for i, x in enumerate((0.0, 40.0)):
        s.pose(i, (x, 0.0, 1.2), stamp_ns=later)
        s.command(i, (8.0, 0.0, 0.0), stamp_ns=later)
    s.persons([(1.0, 0.0, 0.0)], stamp_ns=later)
    b = s.decide(later)
    assert Binding(b.binding[1]) == Binding.PLATFORM


def test_uncertainty_and_radius_reduce_distance() -> None:
    s = near_far_scene()
    s.persons([(6.0, 0.0, 0.0)], position_sigma_m=0.5)
    assert s.decide().nearest_distance_m[0] == pytest.approx(5.5)


def test_no_fly_zone_is_a_cap_of_zero() -> None:
    zone = Zone(id="dock", polygon_xy_m=((35, -5), (45, -5), (45, 5), (35, 5)), speed_limit_mps=0.0)
    b = near_far_scene(Policy(id="z", zones=(zone,))).decide()
    assert Binding(b.binding[1]) == Binding.ZONE and b.cap_mps[1] == 0.0
    assert not b.limited_velocity_mps[1].any()
    assert "no-fly" in b.reason(1)


def test_zone_override_applies_inside_only() -> None:
    strict = PolicyOverrides(safety_factor=4.0)
    zone = Zone(id="packing", polygon_xy_m=((-5, -5), (5, -5), (5, 5), (-5, 5)), overrides=strict)
    s = near_far_scene(Policy(id="z", zones=(zone,)))
    s.pose(1, (40.0, 0.0, 1.2))
    s.persons([(1.0, 0.0, 0.0), (41.0, 0.0, 0.0)])
    b = s.decide()
    assert b.force_cap_mps[0] < b.force_cap_mps[1]
    assert b.flags[0] & Flag.ZONE_OVERRIDE and not b.flags[1] & Flag.ZONE_OVERRIDE
    assert b.row(0).zone_id == "packing"


def quat_tilt(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    return (math.cos(h), math.sin(h), 0.0, 0.0)


def test_tilt_between_models_takes_the_most_severe_bracketing_model() -> None:
    s = near_far_scene(Policy(id="bench", impact_model="bench"))
    caps = {}
    for tilt in (0.0, 20.0, 45.0, 70.0):
        s.pose(0, (0.0, 0.0, 1.2), quat=quat_tilt(tilt))
        b = s.decide()
        caps[tilt] = (float(b.force_cap_mps[0]), int(b.flags[0]))
    level = airframe().impact_models
    chest = regions().regions[1]
    pol = Policy(id="bench", impact_model="bench")
    c0 = force_cap(level[0], airframe(), chest, pol).speed_mps
    c45 = force_cap(level[1], airframe(), chest, pol).speed_mps
    assert caps[0.0][0] == pytest.approx(c0)
    assert caps[45.0][0] == pytest.approx(c45)
    assert caps[20.0][0] == pytest.approx(min(c0, c45))
    assert caps[70.0][0] == pytest.approx(min(c0, c45))
    assert caps[70.0][1] & Flag.ORIENTATION_EXTRAPOLATED
    assert not caps[20.0][1] & Flag.ORIENTATION_EXTRAPOLATED


def test_altitude_bands_pick_every_region_in_reach() -> None:
    pol = Policy(id="alt", region_selection=AltitudeBands(margin_m=0.0))
    s = near_far_scene(pol)
    s.pose(0, (0.0, 0.0, 1.5))  # face and chest bands both in reach: face is stricter
    assert s.decide().row(0).body_region == "face"
    s.pose(0, (0.0, 0.0, 0.6))
    assert s.decide().row(0).body_region == "thigh"
    s.pose(0, (0.0, 0.0, 3.0))  # above every band: the nearest (the head)
    b = s.decide()
    assert b.row(0).body_region == "face" and b.flags[0] & Flag.REGION_NEAREST_BAND


def test_person_height_scales_bands() -> None:
    pol = Policy(id="alt", region_selection=AltitudeBands(margin_m=0.0))
    s = near_far_scene(pol)
    s.pose(0, (0.0, 0.0, 1.0))
    s.persons([(1.0, 0.0, 0.0)], height_m=1.4)  # a child: chest band lower
    b = s.decide()
    assert b.row(0).body_region == "face" or b.row(0).body_region == "chest"
    assert b.flags[0] & Flag.PERSON_HEIGHT_SCALED


@pytest.mark.parametrize(
    "field",
    ["position", "orientation", "velocity", "command", "yaw", "person"],
)
def test_non_finite_input_gives_zero_speed_with_reason(field: str) -> None:
    s = near_far_scene()
    if field == "position":
        s.fleet.position_m[0, 1] = math.nan
    elif field == "orientation":
        s.fleet.orientation_wxyz[0] = (math.inf, 0.0, 0.0, 0.0)
    elif field == "velocity":
        s.fleet.velocity_mps[0, 2] = -math.inf
    elif field == "command":
        s.fleet.cmd_velocity_mps[0, 0] = math.nan
    elif field == "yaw":
        s.fleet.cmd_yaw_rate_rps[0] = math.nan
    else:
        s.persons([(math.nan, 0.0, 0.0)])
    b = s.decide()
    assert np.isfinite(b.limited_velocity_mps).all() and np.isfinite(b.cap_mps).all()
    assert not b.limited_velocity_mps[0].any()
    assert Binding(b.binding[0]).hovers
    assert b.reason(0)
    if field in ("command", "yaw"):  # one drone's bad command leaves the other served
        assert np.linalg.norm(b.limited_velocity_mps[1]) == pytest.approx(8.0)


def test_rejected_payload_marks_the_drone_with_the_reason() -> None:
    s = near_far_scene()
    s.fleet.reject_pose("d0", "position_m[1] is NaN")
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.POSE_INVALID
    assert "position_m[1] is NaN" in b.reason(0)
    assert Binding(b.binding[1]) == Binding.PLATFORM


def test_fixed_region_policy() -> None:
    b = near_far_scene(Policy(id="f", region_selection=FixedRegion(region="thigh"))).decide()
    assert b.row(0).body_region == "thigh"


def test_decision_dict_is_json_ready() -> None:
    import json

    d = near_far_scene().decide().row(0).to_dict()
    text = json.dumps(d)
    assert '"binding": "force"' in text


def test_deciding_a_subset_matches_the_whole_fleet() -> None:
    s = near_far_scene()
    whole = s.decide()
    part = decide_rows(s, [1])
    assert part.drone_ids == ("d1",)
    assert part.cap_mps[0] == whole.cap_mps[1]
    assert (part.limited_velocity_mps[0] == whole.limited_velocity_mps[1]).all()


def decide_rows(s: Scene, rows: list[int]):
    from supervisor.core.engine import decide

    return decide(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts, rows=rows)
