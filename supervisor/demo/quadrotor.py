"""Point-mass quadrotors: first-order velocity tracking, bounded by the airframe's acceleration.

    dv/dt = (v_cmd - v) / tau,   |dv/dt| <= a_max,   |v_cmd| <= v_max

a_max is the airframe's worst-case deceleration (the paper's a = 15 m/s² for the carbon
Cognifly), used for speeding up too. Vectorized over the fleet.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]


class Quadrotors:
    def __init__(
        self, position_m: F64, max_accel_mps2: float, max_speed_mps: float, lag_s: float = 0.08
    ) -> None:
        self.position_m = np.array(position_m, dtype=np.float64)
        self.velocity_mps = np.zeros_like(self.position_m)
        self.max_accel_mps2 = max_accel_mps2
        self.max_speed_mps = max_speed_mps
        self.lag_s = lag_s

    def step(self, command_mps: F64, dt_s: float) -> None:
        cmd = np.asarray(command_mps, dtype=np.float64)
        speed = np.linalg.norm(cmd, axis=1, keepdims=True)
        cmd = np.where(
            speed > self.max_speed_mps, cmd * self.max_speed_mps / np.maximum(speed, 1e-12), cmd
        )
        accel = (cmd - self.velocity_mps) / max(self.lag_s, dt_s)
        a = np.linalg.norm(accel, axis=1, keepdims=True)
        accel = np.where(
            a > self.max_accel_mps2, accel * self.max_accel_mps2 / np.maximum(a, 1e-12), accel
        )
        v0 = self.velocity_mps
        self.velocity_mps = v0 + accel * dt_s
        self.position_m = self.position_m + 0.5 * (v0 + self.velocity_mps) * dt_s

    def speeds_mps(self) -> F64:
        return np.asarray(np.linalg.norm(self.velocity_mps, axis=1))
