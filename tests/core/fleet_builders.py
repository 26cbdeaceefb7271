"""Builders for the core's unit tests: a small airframe, region table and fleet, in code.

Kept independent of the shipped data files so a change to shipped numbers cannot hide a
regression in the core's logic.
"""

from __future__ import annotations

from collections.abc import Sequence

from profiles.models import (
    AirframeProfile,
    BodyRegion,
    BodyRegionTable,
    ImpactModel,
    Policy,
    Polynomial,
    Provenance,
)
from supervisor.core.capmodel import CapModel, Timeouts
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Person, Pose, VelocityCommand
from supervisor.core.state import DetectionState, FleetState, Source

NOW_NS = 1_700_000_000_000_000_000
LEVEL = (1.0, 0.0, 0.0, 0.0)


def impact(tilt_deg: float, e2: float, dt_s: float, ratio: float) -> ImpactModel:
    return ImpactModel(
        tilt_deg=tilt_deg,
        restitution=Polynomial(coeffs=(e2,), valid_speed_mps=(3.0, 4.0)),
        contact_duration_s=Polynomial(coeffs=(dt_s,), valid_speed_mps=(3.0, 4.0)),
        peak_to_average_ratio=ratio,
        f_max_n=100.0,
        tested_speed_mps=3.3,
        n_trials=4,
        provenance=Provenance(source="unit test", date="2026-01-01"),
    )


def airframe(mass_kg: float = 0.27, two_models: bool = True) -> AirframeProfile:
    models = [impact(0.0, 0.146, 0.036, 3.32)]
    if two_models:
        models.append(impact(45.0, 0.112, 0.0383, 3.49))
    return AirframeProfile(
        id="testframe",
        name="test frame",
        mass_kg=mass_kg,
        max_speed_mps=8.0,
        max_decel_mps2=15.0,
        impact_models=tuple(models),
    )


def region(
    rid: str, force_n: float, mass_kg: float, k: float, band: tuple[float, float]
) -> BodyRegion:
    return BodyRegion(
        id=rid,
        name=rid,
        quasi_static_force_n=force_n,
        transient_permitted=rid != "face",
        transient_multiplier=1.0 if rid == "face" else 2.0,
        effective_mass_kg=mass_kg,
        spring_constant_n_per_mm=k,
        height_band_m=band,
    )


def regions() -> BodyRegionTable:
    return BodyRegionTable(
        standard="ISO/TS 15066:2016 Annex A (subset for tests)",
        regions=(
            region("face", 65.0, 4.4, 75.0, (1.45, 1.70)),
            region("chest", 140.0, 40.0, 25.0, (1.10, 1.45)),
            region("thigh", 220.0, 75.0, 50.0, (0.45, 0.90)),
        ),
    )


def model(
    policy: Policy | None = None, frames: Sequence[AirframeProfile] | None = None
) -> CapModel:
    return CapModel(list(frames or [airframe()]), regions(), policy or Policy(id="test"))


class Scene:
    """A fleet and its detections at NOW_NS, with one call to decide."""

    def __init__(self, cap_model: CapModel, n_drones: int, sources: Sequence[Source] | None = None):
        self.model = cap_model
        self.fleet = FleetState([f"d{i}" for i in range(n_drones)], [0] * n_drones)
        self.det = DetectionState(
            list(sources) if sources is not None else [Source("cam", 500_000_000)]
        )
        self.timeouts = Timeouts()

    def pose(self, i: int, pos: tuple[float, float, float], quat=LEVEL, stamp_ns: int = NOW_NS):
        self.fleet.apply_pose(Pose(f"d{i}", stamp_ns, pos, quat, (0.0, 0.0, 0.0)), stamp_ns)

    def command(
        self, i: int, vel: tuple[float, float, float], stamp_ns: int = NOW_NS, yaw: float = 0.0
    ):
        self.fleet.apply_command(VelocityCommand(f"d{i}", stamp_ns, vel, yaw), stamp_ns)

    def persons(
        self,
        positions: Sequence[tuple[float, float, float]],
        source: str = "cam",
        stamp_ns: int = NOW_NS,
        **kw: float,
    ) -> None:
        people = tuple(Person(f"p{j}", p, **kw) for j, p in enumerate(positions))  # type: ignore[arg-type]
        self.det.apply(Detections(source, stamp_ns, people), stamp_ns)

    def decide(self, now_ns: int = NOW_NS) -> DecisionBatch:
        return decide(self.model, self.fleet, self.det.snapshot(now_ns), now_ns, self.timeouts)
