"""The per-drone fast path (core/scalar.py) returns the vectorized core's batch, bit for bit.

Random fleets over every shipped airframe, region table and policy, plus policies built here
to reach what the shipped ones do not (altitude bands scaled by person height, zone overrides
changing region selection, human approach speed, airframe radius): random positions inside and
outside zones and bands, tilts on, between and beyond the measured impact models, persons with
and without height, velocity and uncertainty, aged frames, stale and unconfigured sources with
coverage polygons, stale and invalid poses and commands, and row subsets with repeats.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from profiles.loading import (
    list_airframes,
    list_policies,
    load_airframe,
    load_body_regions,
    load_policy,
)
from profiles.models import AltitudeBands, FixedRegion, Policy, PolicyOverrides, Zone
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide, decide_vectorized
from supervisor.core.inputs import Detections, Person
from supervisor.core.scalar import decide_scalar
from supervisor.core.state import DetectionState, FleetState, Source

NOW_NS = 1_700_000_000_000_000_000
HALL = ((-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0))


def _models() -> dict[str, CapModel]:
    regions = load_body_regions()
    frames = [load_airframe(a) for a in list_airframes()]
    frames.append(frames[0].model_copy(update={"id": "wide", "radius_m": 0.15}))
    out = {p: CapModel(frames, regions, load_policy(p, regions)) for p in list_policies()}
    bands = AltitudeBands(margin_m=0.05, scale_by_person_height=True)
    out["built"] = CapModel(
        frames,
        regions,
        Policy(
            id="built",
            region_selection=bands,
            human_speed_mps=1.6,
            response_latency_s=0.15,
            margin_m=0.3,
            zones=(
                Zone(
                    id="aisle",
                    polygon_xy_m=((-10.0, -10.0), (0.0, -10.0), (0.0, 0.0), (-10.0, 0.0)),
                    z_range_m=(0.0, 3.0),
                    speed_limit_mps=1.0,
                    overrides=PolicyOverrides(
                        safety_factor=2.0, region_selection=FixedRegion(region="skull_forehead")
                    ),
                ),
                Zone(
                    id="nofly",
                    polygon_xy_m=((5.0, 5.0), (9.0, 5.0), (9.0, 9.0)),
                    speed_limit_mps=0.0,
                ),
                Zone(
                    id="careful",
                    polygon_xy_m=((-5.0, -5.0), (12.0, -5.0), (12.0, 12.0), (-5.0, 12.0)),
                    overrides=PolicyOverrides(human_speed_mps=2.0, margin_m=1.0),
                ),
            ),
        ),
    )
    return out


MODELS = _models()


def _quat(rng: np.random.Generator) -> tuple[float, float, float, float]:
    kind = rng.integers(4)
    if kind == 0:
        return (1.0, 0.0, 0.0, 0.0)
    tilt = float(
        rng.choice([0.0, 22.5, 45.0, 47.0, 60.0, 120.0, 180.0])
        if kind == 1
        else rng.uniform(0, 180)
    )
    axis = rng.normal(size=2)
    axis /= np.linalg.norm(axis)
    h = math.radians(tilt) / 2
    scale = float(rng.choice([1.0, 1.0, 0.5, 3.0]))  # non-unit quaternions are normalised
    return (scale * math.cos(h), scale * math.sin(h) * axis[0], scale * math.sin(h) * axis[1], 0.0)


def _scene(rng: np.random.Generator, model: CapModel) -> tuple[FleetState, DetectionState]:
    n = int(rng.integers(1, 9))
    fleet = FleetState([f"d{i}" for i in range(n)], rng.integers(0, len(model.airframes), size=n))
    for i in range(n):
        fleet.position_m[i] = (rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(-0.5, 4.0))
        fleet.orientation_wxyz[i] = _quat(rng)
        fleet.velocity_mps[i] = rng.normal(size=3)
        fleet.pose_stamp_ns[i] = NOW_NS - int(rng.choice([0, 10**7, 3 * 10**8]))
        speed = float(rng.choice([0.0, 0.5, 3.0, 12.0, 40.0]))
        fleet.cmd_velocity_mps[i] = rng.normal(size=3) * speed
        fleet.cmd_yaw_rate_rps[i] = rng.normal()
        fleet.cmd_stamp_ns[i] = NOW_NS - int(rng.choice([0, 10**7, 3 * 10**8]))
        if rng.random() < 0.1:
            fleet.reject_pose(f"d{i}", "pose rejected: test")
        if rng.random() < 0.1:
            fleet.reject_command(f"d{i}", "command rejected: test")
    sources = [
        Source("cam-a", 500_000_000, None if rng.random() < 0.5 else HALL),
        Source("cam-b", 200_000_000, ((-5.0, -5.0), (5.0, -5.0), (0.0, 8.0))),
    ]
    if rng.random() < 0.1:
        sources = []  # nobody watching
    det = DetectionState(sources)
    for sid in ("cam-a", "cam-b", "drone-eye"):
        if rng.random() < 0.2:
            continue  # silent
        people = tuple(
            Person(
                f"p{j}",
                (rng.uniform(-15, 15), rng.uniform(-15, 15), 0.0),
                velocity_mps=None if rng.random() < 0.5 else tuple(rng.normal(size=3)),
                height_m=None if rng.random() < 0.5 else float(rng.uniform(1.0, 2.0)),
                position_sigma_m=float(rng.choice([0.0, 0.1, 0.5])),
            )
            for j in range(int(rng.integers(0, 4)))
        )
        stamp = NOW_NS - int(rng.choice([0, 5 * 10**7, 3 * 10**8, 6 * 10**8]))
        det.apply(Detections(sid, stamp, people), stamp)  # type: ignore[arg-type]
    return fleet, det


def _assert_same(a: DecisionBatch, b: DecisionBatch) -> None:
    for f in dataclasses.fields(DecisionBatch):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray), f.name
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert x.tobytes() == y.tobytes(), f"{f.name}: {x} != {y}"  # bit for bit
        else:
            assert x == y, f.name


@pytest.mark.parametrize("policy", sorted(MODELS))
def test_fast_path_matches_vectorized_core_bit_for_bit(policy: str) -> None:
    model = MODELS[policy]
    rng = np.random.default_rng(sum(map(ord, policy)))
    timeouts = Timeouts()
    decided = 0
    for _ in range(250):
        fleet, det = _scene(rng, model)
        now = NOW_NS + int(rng.integers(0, 2 * 10**8))
        persons = det.snapshot(now)
        n = len(fleet)
        rows = rng.integers(0, n, size=int(rng.integers(1, n + 2))).tolist()
        for subset in (rows, list(range(n))):
            fast = decide_scalar(model, fleet, persons, now, timeouts, subset)
            assert fast is not None  # every input here is finite: the fast path must decide
            _assert_same(fast, decide_vectorized(model, fleet, persons, now, timeouts, subset))
            decided += len(subset)
    assert decided > 1000


def test_bindings_and_flags_are_all_exercised() -> None:
    """The random scenes reach every cap, hover and flag, so the equality above means something."""
    bindings: set[int] = set()
    flags = 0
    rng = np.random.default_rng(7)
    for name in ("built", "warehouse-altitude", "paper-validation"):
        for _ in range(150):
            fleet, det = _scene(rng, MODELS[name])
            batch = decide_scalar(
                MODELS[name], fleet, det.snapshot(NOW_NS), NOW_NS, Timeouts(), range(len(fleet))
            )
            assert batch is not None
            bindings |= set(batch.binding.tolist())
            flags |= int(np.bitwise_or.reduce(batch.flags))
    assert bindings >= {0, 1, 2, 3, 4, 5, 6, 7}  # all but INPUT_NONFINITE (vectorized only)
    assert flags == 255


@pytest.mark.parametrize(
    "spoil",
    [
        lambda f, d: f.position_m.__setitem__((0, 1), math.nan),
        lambda f, d: f.orientation_wxyz.__setitem__(0, (0.0, 0.0, 0.0, 0.0)),
        lambda f, d: f.velocity_mps.__setitem__((0, 2), math.inf),
        lambda f, d: f.cmd_velocity_mps.__setitem__((0, 0), math.nan),
        lambda f, d: f.cmd_yaw_rate_rps.__setitem__(0, -math.inf),
        lambda f, d: d.apply(
            Detections("cam-a", NOW_NS, (Person("x", (math.nan, 0.0, 0.0)),)), NOW_NS
        ),
    ],
)
def test_non_finite_input_is_left_to_the_vectorized_core(spoil) -> None:
    model = MODELS["default"]
    fleet, det = _scene(np.random.default_rng(3), model)
    spoil(fleet, det)
    persons = det.snapshot(NOW_NS)
    assert decide_scalar(model, fleet, persons, NOW_NS, Timeouts(), [0]) is None
    via_dispatch = decide(model, fleet, persons, NOW_NS, Timeouts(), rows=[0])
    _assert_same(via_dispatch, decide_vectorized(model, fleet, persons, NOW_NS, Timeouts(), [0]))
    assert via_dispatch.binding[0] >= 4 and not via_dispatch.limited_velocity_mps[0].any()


def test_dispatch_uses_either_path_with_the_same_answer() -> None:
    model = MODELS["built"]
    rng = np.random.default_rng(11)
    for _ in range(50):
        fleet, det = _scene(rng, model)
        persons = det.snapshot(NOW_NS)
        for rows in (None, [0], list(range(len(fleet))) * 8):
            _assert_same(
                decide(model, fleet, persons, NOW_NS, Timeouts(), rows),
                decide_vectorized(model, fleet, persons, NOW_NS, Timeouts(), rows),
            )


def test_drones_on_zone_vertices_and_edges_match() -> None:
    """The fast path tests a zone's polygon only within its y extent: drones exactly at the
    lowest and highest vertex y, on vertices and edges, decide as the vectorized core does."""
    from supervisor.core.geometry import points_in_polygon
    from supervisor.core.scalar_tables import edges_of, inside

    rng = np.random.default_rng(5)
    for name in ("built", "warehouse-altitude"):
        model = MODELS[name]
        for poly in model.zone_polygons:
            xs = sorted({*poly[:, 0].tolist(), float(poly[:, 0].mean())})
            ys = sorted({*poly[:, 1].tolist(), float(poly[:, 1].mean())})
            pts = np.array([(x + dx, y) for x in xs for y in ys for dx in (-1e-9, 0.0, 1e-9)])
            edges = edges_of(poly)
            expect = points_in_polygon(pts, poly).tolist()
            assert [inside(x, y, edges) for x, y in pts.tolist()] == expect
            for start in range(0, len(pts), 8):
                chunk = pts[start : start + 8]
                _, det = _scene(rng, model)  # persons and sources
                fleet = FleetState([f"e{i}" for i in range(len(chunk))], [0] * len(chunk))
                for i, (x, y) in enumerate(chunk.tolist()):
                    fleet.position_m[i] = (x, y, 1.0)
                    fleet.pose_stamp_ns[i] = fleet.cmd_stamp_ns[i] = NOW_NS
                    fleet.cmd_velocity_mps[i] = (3.0, 0.0, 0.0)
                persons = det.snapshot(NOW_NS)
                rows = list(range(len(chunk)))
                fast = decide_scalar(model, fleet, persons, NOW_NS, Timeouts(), rows)
                assert fast is not None
                _assert_same(fast, decide_vectorized(model, fleet, persons, NOW_NS, Timeouts()))


def test_finite_inputs_whose_sum_overflows_are_left_to_the_vectorized_core() -> None:
    """The fast path screens a drone's inputs by their sum: finite values that overflow it are
    not decided there (never wrongly, only by the other path)."""
    model = MODELS["default"]
    fleet, det = _scene(np.random.default_rng(4), model)
    fleet.velocity_mps[0] = (1e308, 1e308, 0.0)  # finite, read only for its finiteness
    fleet.pose_invalid[0] = False
    persons = det.snapshot(NOW_NS)
    assert decide_scalar(model, fleet, persons, NOW_NS, Timeouts(), [0]) is None
    _assert_same(
        decide(model, fleet, persons, NOW_NS, Timeouts(), rows=[0]),
        decide_vectorized(model, fleet, persons, NOW_NS, Timeouts(), [0]),
    )


@pytest.mark.parametrize("policy", ["built", "warehouse-altitude", "default"])
def test_drones_on_band_bounds_match_computed_and_looked_up(policy: str) -> None:
    """The fast path looks the regions in reach up by altitude cell (scalar_bands): drones on
    every band bound and one ulp either side decide as the vectorized core does, both when a
    cell is first computed and when it is found again."""
    from supervisor.core.scalar_tables import tables_of

    model = MODELS[policy]
    tables = tables_of(model)
    tables.band_cells.clear()
    det = DetectionState([Source("cam-a", 500_000_000)])
    person = Person("p0", (0.0, 0.0, 0.0), height_m=1.62)
    det.apply(Detections("cam-a", NOW_NS, (person,)), NOW_NS)
    persons = det.snapshot(NOW_NS)

    def fleet_at(zs: list[float]) -> FleetState:
        fleet = FleetState([f"d{i}" for i in range(len(zs))], [0] * len(zs))
        for i, z in enumerate(zs):
            fleet.position_m[i] = (0.5, 0.5, z)
            fleet.pose_stamp_ns[i] = fleet.cmd_stamp_ns[i] = NOW_NS
            fleet.cmd_velocity_mps[i] = (3.0, 0.0, 0.0)
        return fleet

    decide_scalar(model, fleet_at([1.0]), persons, NOW_NS, Timeouts(), [0])  # bounds known
    edges = sorted({e for cells in tables.band_cells.values() for e in cells.edges})
    assert len(edges) > 4 or policy == "default"  # default: one fixed region, no bands
    zs = [z for e in edges for z in (math.nextafter(e, -math.inf), e, math.nextafter(e, math.inf))]
    zs += [-1.0, 0.0, 5.0]  # below and above every band: the nearest band
    for _ in range(2):  # computed, then looked up
        for start in range(0, len(zs), 8):
            fleet = fleet_at(zs[start : start + 8])
            rows = list(range(len(fleet)))
            fast = decide_scalar(model, fleet, persons, NOW_NS, Timeouts(), rows)
            assert fast is not None
            _assert_same(fast, decide_vectorized(model, fleet, persons, NOW_NS, Timeouts()))


def test_band_cells_are_bounded_and_start_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """Person heights vary: the cells are kept for at most MAX_KEYS heights, then rebuilt."""
    from supervisor.core import scalar_bands
    from supervisor.core.scalar_tables import tables_of

    monkeypatch.setattr(scalar_bands, "MAX_KEYS", 3)
    model = MODELS["built"]
    tables = tables_of(model)
    rng = np.random.default_rng(9)
    for k in range(12):
        det = DetectionState([Source("cam-a", 500_000_000)])
        person = Person("p0", (1.0, 1.0, 0.0), height_m=1.5 + 0.03 * k)
        det.apply(Detections("cam-a", NOW_NS, (person,)), NOW_NS)
        persons = det.snapshot(NOW_NS)
        fleet = FleetState(["a", "b"], [0, 0])
        for i in range(2):
            fleet.position_m[i] = (1.0, 1.5, float(rng.uniform(0.0, 2.5)))
            fleet.pose_stamp_ns[i] = fleet.cmd_stamp_ns[i] = NOW_NS
        fast = decide_scalar(model, fleet, persons, NOW_NS, Timeouts(), [0, 1])
        assert fast is not None
        _assert_same(fast, decide_vectorized(model, fleet, persons, NOW_NS, Timeouts()))
        assert len(tables.band_cells) <= 3
