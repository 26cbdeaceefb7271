"""The force-field mission: attraction to the lane's far end, repulsion from people.

Each drone is pulled toward its current attraction point at cruise speed and pushed away from
every person within `repulsion_radius_m` (gain × (1/d - 1/R), horizontal). Reaching the point
counts a crossing and swaps the goal to the other side.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from supervisor.demo.scenario import Scenario

F64 = npt.NDArray[np.float64]


class ForceField:
    def __init__(self, s: Scenario, start_m: F64) -> None:
        self.s = s
        self.goal_x_m = -np.sign(start_m[:, 0]) * s.half_length_m
        self.lane_y_m = start_m[:, 1].copy()
        self.crossings = np.zeros(len(start_m), dtype=np.int64)

    def command_mps(self, position_m: F64, persons_m: F64) -> F64:
        s = self.s
        goal = np.column_stack(
            [self.goal_x_m, self.lane_y_m, np.full(len(position_m), s.altitude_m)]
        )
        to_goal = goal - position_m
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
        reached = dist[:, 0] < s.goal_radius_m
        self.crossings += reached
        self.goal_x_m = np.where(reached, -self.goal_x_m, self.goal_x_m)
        attract = to_goal / np.maximum(dist, 1e-9) * np.minimum(1.0, dist / 2.0)
        push = np.zeros_like(position_m)
        for q in persons_m:
            d = position_m[:, :2] - q[None, :2]
            r = np.linalg.norm(d, axis=1, keepdims=True)
            w = np.where(
                r < s.repulsion_radius_m,
                s.repulsion_gain * (1.0 / np.maximum(r, 0.2) - 1.0 / s.repulsion_radius_m),
                0.0,
            )
            push[:, :2] += d / np.maximum(r, 1e-9) * w
        v = attract + push
        n = np.linalg.norm(v, axis=1, keepdims=True)
        return np.asarray(v / np.maximum(n, 1e-9) * s.cruise_mps * np.minimum(1.0, n))
