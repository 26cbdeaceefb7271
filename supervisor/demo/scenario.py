"""The validation scenario (paper, "Safety Governor Validation"), as data.

A hall with two attraction points per lane on opposite sides (x = ±half_length_m); drones shuttle
between them at chest height, and three people walk back and forth across the lanes. All
positions are world frame (x, y horizontal, z up), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Scenario:
    n_drones: int = 6
    half_length_m: float = 22.0  # attraction points at x = ±half_length_m
    lane_spacing_m: float = 2.0
    altitude_m: float = 1.3  # chest height of a 1.75 m adult
    cruise_mps: float = 8.0
    goal_radius_m: float = 0.8  # an attraction point counts as reached within this
    repulsion_radius_m: float = 3.0
    repulsion_gain: float = 6.0
    n_people: int = 3
    person_speed_mps: float = 1.2
    person_height_m: float = 1.75
    walk_half_span_m: float = 7.0  # people walk across the lanes, y in ±this
    detector_hz: float = 10.0
    detector_sigma_m: float = 0.1
    control_hz: float = 50.0
    seed: int = 7

    def lanes_y_m(self) -> F64:
        k = np.arange(self.n_drones, dtype=np.float64)
        return (k - (self.n_drones - 1) / 2.0) * self.lane_spacing_m

    def start_positions_m(self) -> F64:
        """Drones start at alternate ends of their lanes."""
        x = np.where(np.arange(self.n_drones) % 2 == 0, -1.0, 1.0) * self.half_length_m
        return np.column_stack([x, self.lanes_y_m(), np.full(self.n_drones, self.altitude_m)])

    def person_lines_x_m(self) -> F64:
        """Each person walks along y at a fixed x, spread over the middle of the hall."""
        if self.n_people == 1:
            return np.zeros(1)
        return np.linspace(-0.25, 0.25, self.n_people) * self.half_length_m


class People:
    """People walking back and forth across the lanes (deterministic from the seed)."""

    def __init__(self, s: Scenario) -> None:
        rng = np.random.default_rng(s.seed)
        self.s = s
        self.x_m = s.person_lines_x_m()
        self.phase_m = rng.uniform(0.0, 4.0 * s.walk_half_span_m, s.n_people)
        self.ids = tuple(f"p{k + 1}" for k in range(s.n_people))

    def positions_m(self, t_s: float) -> F64:
        """(M, 3) floor positions at time t (triangle wave in y)."""
        span = 2.0 * self.s.walk_half_span_m
        u = (self.phase_m + self.s.person_speed_mps * t_s) % (2.0 * span)
        y = np.where(u < span, u, 2.0 * span - u) - self.s.walk_half_span_m
        return np.column_stack([self.x_m, y, np.zeros_like(y)])

    def velocities_mps(self, t_s: float) -> F64:
        span = 2.0 * self.s.walk_half_span_m
        u = (self.phase_m + self.s.person_speed_mps * t_s) % (2.0 * span)
        vy = np.where(u < span, 1.0, -1.0) * self.s.person_speed_mps
        return np.column_stack([np.zeros_like(vy), vy, np.zeros_like(vy)])
