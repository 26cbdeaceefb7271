"""The fleet and detection state (supervisor/core/state.py): refusals, staleness and the
copies the core decides on, each checked by what a reader of the state sees.

Found by mutation testing (docs/mutation.md, "Results: geometry.py, state.py and the rest of
chain_check.py"): each test fails on mutants of state.py that the rest of tests/core let
through.
"""

from __future__ import annotations

import numpy as np
import pytest

from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.reasons import Binding
from supervisor.core.state import DetectionState, FleetState, Source
from tests.core.fleet_builders import NOW_NS, Scene, model

MS = 1_000_000
LEVEL = (1.0, 0.0, 0.0, 0.0)


def _pose(drone: str, x: float, stamp_ns: int = NOW_NS) -> Pose:
    return Pose(drone, stamp_ns, (x, 0.0, 1.0), LEVEL, (0.0, 0.0, 0.0))


def test_a_rejected_command_hovers_its_drone_with_the_reason() -> None:
    s = Scene(model(), 2)
    for i in range(2):
        s.pose(i, (0.0, 10.0 * i, 1.3))
        s.command(i, (1.0, 0.0, 0.0))
    s.fleet.reject_command("d0", "velocity_mps[2] is NaN")
    assert s.fleet.invalid_reason == ["command rejected: velocity_mps[2] is NaN", None]
    b = s.decide()
    assert Binding(b.binding[0]) == Binding.COMMAND_INVALID
    assert "velocity_mps[2] is NaN" in b.reason(0)
    assert not b.limited_velocity_mps[0].any()
    assert Binding(b.binding[1]) != Binding.COMMAND_INVALID


def test_a_copy_or_a_subset_of_the_fleet_takes_inputs_by_drone_id() -> None:
    fleet = FleetState(["a", "b", "c"], [0, 0, 0])
    for k, d in enumerate(fleet.ids):
        fleet.apply_pose(_pose(d, float(k)), NOW_NS)
    copy = fleet.copy()
    assert copy.apply_pose(_pose("b", 7.0), NOW_NS) == 1
    assert copy.position_m[:, 0].tolist() == [0.0, 7.0, 2.0]
    assert fleet.position_m[:, 0].tolist() == [0.0, 1.0, 2.0]  # the original is untouched
    sub = fleet.take([2, 0])
    assert sub.ids == ("c", "a") and len(sub) == 2
    assert sub.apply_command(VelocityCommand("a", NOW_NS, (0.5, 0.0, 0.0)), NOW_NS) == 1
    assert sub.cmd_velocity_mps[:, 0].tolist() == [0.0, 0.5]
    assert fleet.cmd_velocity_mps[:, 0].tolist() == [0.0, 0.0, 0.0]


def _frame(source: str, stamp_ns: int, *xs: float) -> Detections:
    return Detections(source, stamp_ns, tuple(Person(f"p{x:g}", (x, 0.0, 0.0)) for x in xs))


def test_a_rejected_source_is_stale_and_its_persons_dropped_until_its_next_frame() -> None:
    det = DetectionState([Source("cam", 500 * MS), Source("lidar", 500 * MS)])
    det.apply(_frame("cam", NOW_NS, 1.0), NOW_NS)
    det.apply(_frame("lidar", NOW_NS, 2.0), NOW_NS)
    assert det.snapshot(NOW_NS).source_stale.tolist() == [False, False]
    assert det.reject("cam") == 0
    snap = det.snapshot(NOW_NS + MS)
    assert snap.source_ids == ("cam", "lidar")  # no source added for the refusal
    assert snap.source_stale.tolist() == [True, False]
    assert snap.person_ids == ("p2",) and snap.position_m[:, 0].tolist() == [2.0]
    det.apply(_frame("cam", NOW_NS + 2 * MS, 3.0), NOW_NS + 2 * MS)
    snap = det.snapshot(NOW_NS + 2 * MS)
    assert snap.source_stale.tolist() == [False, False]
    assert sorted(snap.person_ids) == ["p2", "p3"]


def test_a_frame_after_a_refusal_is_seen_even_with_no_snapshot_between() -> None:
    """The fused persons are reused while nothing changed: a refusal then a new frame, with no
    snapshot between, is a change, whatever the count of changes in between."""
    det = DetectionState([Source("cam", 500 * MS)])
    det.apply(_frame("cam", NOW_NS, 1.0), NOW_NS)
    assert det.snapshot(NOW_NS).person_ids == ("p1",)
    det.reject("cam")
    det.apply(_frame("cam", NOW_NS + MS, 4.0), NOW_NS + MS)
    snap = det.snapshot(NOW_NS + MS)
    assert snap.person_ids == ("p4",) and snap.position_m[:, 0].tolist() == [4.0]
    assert not snap.source_stale.any()


def test_an_unconfigured_source_rejected_is_added_but_never_stale() -> None:
    det = DetectionState([Source("cam", 500 * MS)])
    det.apply(_frame("cam", NOW_NS, 1.0), NOW_NS)
    assert det.snapshot(NOW_NS).source_ids == ("cam",)  # the fused arrays, kept until a change
    assert det.reject("drone-eye") == 1
    snap = det.snapshot(NOW_NS)
    assert snap.source_ids == ("cam", "drone-eye")
    assert snap.source_required.tolist() == [True, False]
    assert snap.source_stale.tolist() == [False, False]
    assert np.array_equal(snap.position_m[:, 0], [1.0])


def test_a_source_listed_twice_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"^detection source 'cam' is listed twice$"):
        DetectionState([Source("cam", 500 * MS), Source("lidar", 500 * MS), Source("cam", MS)])


def test_a_fleet_is_refused_with_repeated_ids_or_an_airframe_list_of_another_length() -> None:
    with pytest.raises(ValueError, match=r"^drone ids must be unique$"):
        FleetState(["a", "b", "a"], [0, 0, 0])
    with pytest.raises(ValueError):
        FleetState(["a", "b"], [0])
    with pytest.raises(ValueError):
        FleetState(["a", "b"], [0, 0, 0])


def test_a_frame_of_integer_numbers_gives_float64_persons() -> None:
    """The snapshot's person arrays are float64 (PersonSnapshot) whatever numbers a caller
    built its persons with."""
    det = DetectionState([Source("cam", 500 * MS)])
    people = (Person("p", (1, 2, 0), velocity_mps=(0, 1, 0), height_m=2, position_sigma_m=0),)
    det.apply(Detections("cam", NOW_NS, people), NOW_NS)
    snap = det.snapshot(NOW_NS)
    for name, want in (
        ("position_m", [[1.0, 2.0, 0.0]]),
        ("sigma_m", [0.0]),
        ("height_m", [2.0]),
        ("speed_bound_mps", [1.0]),
    ):
        got = getattr(snap, name)
        assert got.dtype == np.float64 and got.tolist() == want, name


def test_an_unconfigured_sources_persons_count_for_the_default_half_second() -> None:
    det = DetectionState([Source("cam", 100 * MS)])
    det.apply(_frame("drone-eye", NOW_NS, 1.0), NOW_NS)
    assert det.sources[1] == Source("drone-eye", 500 * MS, None, required=False)
    assert det.snapshot(NOW_NS + 500 * MS).person_ids == ("p1",)
    assert det.snapshot(NOW_NS + 500 * MS + 1).person_ids == ()


def test_a_source_is_fresh_up_to_its_timeout_and_stale_one_nanosecond_after() -> None:
    det = DetectionState([Source("cam", 100 * MS)])
    det.apply(_frame("cam", NOW_NS, 1.0), NOW_NS)
    at = det.snapshot(NOW_NS + 100 * MS)
    assert at.source_stale.tolist() == [False] and at.person_ids == ("p1",)
    assert at.age_ns.dtype == np.int64 and at.age_ns.tolist() == [100 * MS]
    after = det.snapshot(NOW_NS + 100 * MS + 1)
    assert after.source_stale.tolist() == [True] and after.person_ids == ()
    # the arrays' types hold with nobody in view too (what instants.py stacks)
    assert after.source_stale.dtype == np.bool_ and after.age_ns.dtype == np.int64
    assert after.position_m.shape == (0, 3)
