"""The paper's five configurations as synthesis parameters (means and SDs of its table).

Derived truth: impact speed v = sqrt(2·EC_i/m), restitution e = sqrt(EC_r), and the
rigid-body impulse J = m·v·(1 + e). For Carbon-45° that J (1.06 N·s) is 28 % below the
table's measured 1.468 N·s; a synthetic trial keeps J = m·v·(1 + e), so its F_max·Δt/J is
higher than the table's (see docs/trials.md).
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict


class SynthRow(BaseModel):
    """One configuration: airframe and one table row (means and SDs)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    airframe_id: str
    name: str
    mass_kg: float
    tilt_deg: float
    max_speed_mps: float
    max_decel_mps2: float = 15.0
    ec_i_j: float
    ec_i_sd_j: float
    ec_r: float  # fraction
    ec_r_sd: float
    f_max_n: float
    f_max_sd_n: float
    duration_s: float
    duration_sd_s: float

    @property
    def speed_mps(self) -> float:
        return math.sqrt(2.0 * self.ec_i_j / self.mass_kg)

    @property
    def restitution(self) -> float:
        return math.sqrt(self.ec_r)


def _row(
    aid: str,
    name: str,
    m: float,
    tilt: float,
    vmax: float,
    f: tuple[float, float],
    dt_ms: tuple[float, float],
    eci: tuple[float, float],
    ecr: tuple[float, float],
) -> SynthRow:
    return SynthRow(
        airframe_id=aid,
        name=name,
        mass_kg=m,
        tilt_deg=tilt,
        max_speed_mps=vmax,
        f_max_n=f[0],
        f_max_sd_n=f[1],
        duration_s=dt_ms[0] / 1e3,
        duration_sd_s=dt_ms[1] / 1e3,
        ec_i_j=eci[0],
        ec_i_sd_j=eci[1],
        ec_r=ecr[0] / 100,
        ec_r_sd=ecr[1] / 100,
    )


# The paper's "Experimental Results" table (F_max N, Δt ms, EC_i J, EC_r %, each mean and SD);
# masses from its "Material Properties" table; max speeds: Cognifly and Avata cruise 8 m/s
# (paper), Flywoo 20 m/s (paper).
# fmt: off
ROWS: dict[str, SynthRow] = {
    "bamboo-0": _row("cognifly-bamboo", "Cognifly (bamboo rods, TPU joints)", 0.25, 0.0, 8.0,
                     (84.4, 3.3), (41.4, 11.3), (1.42, 0.09), (16.4, 2.9)),
    "carbon-0": _row("cognifly-carbon", "Cognifly (carbon rods, TPU joints)", 0.27, 0.0, 8.0,
                     (105.6, 7.0), (36.0, 3.3), (1.42, 0.06), (14.6, 0.5)),
    "flywoo-0": _row("flywoo-flylens", "Flywoo FlyLens 85", 0.25, 0.0, 20.0,
                     (120.8, 11.7), (17.2, 0.2), (1.57, 0.01), (12.8, 0.4)),
    "avata-0": _row("dji-avata", "DJI Avata", 0.41, 0.0, 8.0,
                    (230.4, 27.3), (22.1, 0.9), (2.41, 0.15), (14.9, 0.9)),
    "carbon-45": _row("cognifly-carbon", "Cognifly (carbon rods, TPU joints)", 0.27, 45.0, 8.0,
                      (133.9, 30.0), (38.3, 1.9), (1.16, 0.09), (11.2, 0.1)),
}
# fmt: on
