"""Every shipped file loads, and the shipped numbers reproduce the paper's tables."""

from __future__ import annotations

import hashlib
import math
from importlib import resources

import pytest

from profiles.loading import (
    list_airframes,
    list_policies,
    load_airframe,
    load_airframe_with_hash,
    load_body_regions,
    load_body_regions_with_hash,
    load_policy,
)
from profiles.models import ForceMetric, ImpactModelKind
from profiles.physics import average_force_n, bench_force_n, predicted_impulse_ns

# The paper's table "Experimental Results" (means, n = 4): (airframe, tilt) ->
# (F_max N, Δt s, J N·s, EC_i J, EC_r fraction).
TABLE = {
    ("cognifly-bamboo", 0.0): (84.4, 0.0414, 1.181, 1.42, 0.164),
    ("cognifly-carbon", 0.0): (105.6, 0.0360, 1.144, 1.42, 0.146),
    ("flywoo-flylens", 0.0): (120.8, 0.0172, 1.192, 1.57, 0.128),
    ("dji-avata", 0.0): (230.4, 0.0221, 1.846, 2.41, 0.149),
    ("cognifly-carbon", 45.0): (133.9, 0.0383, 1.468, 1.16, 0.112),
}
# Table "Material Properties", grams.
MASS_KG = {"cognifly-bamboo": 0.25, "cognifly-carbon": 0.27, "flywoo-flylens": 0.25,
           "dji-avata": 0.41}  # fmt: skip


def _model(airframe_id: str, tilt: float):
    a = load_airframe(airframe_id)
    return a, next(m for m in a.impact_models if m.tilt_deg == tilt)


def test_shipped_ids() -> None:
    assert list_airframes() == sorted(MASS_KG)
    assert {"default", "paper-validation", "warehouse-altitude"} <= set(list_policies())


@pytest.mark.parametrize("airframe_id", sorted(MASS_KG))
def test_airframe_loads_with_table_mass_and_hash(airframe_id: str) -> None:
    loaded = load_airframe_with_hash(airframe_id)
    assert loaded.model.id == airframe_id
    assert loaded.model.mass_kg == MASS_KG[airframe_id]
    data = resources.files("profiles").joinpath(f"data/airframes/{airframe_id}.toml").read_bytes()
    assert loaded.sha256 == hashlib.sha256(data).hexdigest()


def test_every_policy_loads() -> None:
    for policy_id in list_policies():
        assert load_policy(policy_id).id == policy_id


def test_policies_say_what_the_brief_and_paper_say() -> None:
    default = load_policy("default")
    assert default.force_metric == ForceMetric.PEAK
    paper = load_policy("paper-validation")
    assert paper.force_metric == ForceMetric.AVERAGE
    assert paper.impact_model == ImpactModelKind.BENCH
    assert (paper.response_latency_s, paper.margin_m, paper.human_speed_mps) == (0.1, 1.2, 0.0)
    assert paper.region_selection.mode == "fixed"
    warehouse = load_policy("warehouse-altitude")
    assert warehouse.region_selection.mode == "altitude"
    assert warehouse.human_speed_mps == 1.6
    limits = {z.id: z.speed_limit_mps for z in warehouse.zones}
    assert 0.0 in limits.values()  # a no-fly zone
    assert any(v is not None and v > 0.0 for v in limits.values())  # a slow zone


@pytest.mark.parametrize("key", [k for k in TABLE if k[1] == 0.0])
def test_predicted_impulse_matches_measured_j_within_10_percent(key: tuple[str, float]) -> None:
    airframe, model = _model(*key)
    j_measured = TABLE[key][2]
    j = predicted_impulse_ns(model, airframe.mass_kg, model.tested_speed_mps)
    assert j == pytest.approx(j_measured, rel=0.10)
    assert model.impulse_ns == j_measured


@pytest.mark.parametrize("key", sorted(TABLE))
def test_row_derivations(key: tuple[str, float]) -> None:
    f_max, dt, j, ec_i, ec_r = TABLE[key]
    airframe, model = _model(*key)
    # v = sqrt(2 EC_i / m), at the table's mass
    assert model.tested_speed_mps == pytest.approx(math.sqrt(2 * ec_i / airframe.mass_kg), 1e-3)
    assert model.f_max_n == f_max
    # ratio = F_max / (J / Δt)
    assert model.peak_to_average_ratio == pytest.approx(f_max / (j / dt), rel=1e-3)
    # Δt is the table's, unless the row's J exceeds m·v·(1+e) (Carbon-45°): then the effective
    # Δt = m·v·(1+e)/(J/Δt) that reproduces the measured average force (the safe side).
    momentum = airframe.mass_kg * model.tested_speed_mps * (1 + math.sqrt(ec_r))
    dt_expected = dt if momentum >= j * 0.999 else momentum / (j / dt)
    assert model.contact_duration_s(model.tested_speed_mps) == pytest.approx(dt_expected, rel=2e-3)
    # so the model never predicts less than the bench measured, at the bench's speed
    v = model.tested_speed_mps
    peak = bench_force_n(model, airframe.mass_kg, v, ForceMetric.PEAK, "hold")
    assert peak >= f_max * (1 - 2e-3)
    assert bench_force_n(model, airframe.mass_kg, v, ForceMetric.AVERAGE, "hold") >= (j / dt) * (
        1 - 2e-3
    )
    assert model.n_trials == 4
    # E_r at the tested speed: the table's EC_r (the carbon 0° fit: within 0.5 points)
    assert model.restitution(model.tested_speed_mps) == pytest.approx(ec_r, abs=0.005)


def test_carbon_0_ships_the_rows_constant_not_the_papers_quadratic() -> None:
    """One tested speed cannot justify a quadratic (issue 14): the row's EC_r is shipped. The
    paper's printed fit, read as E_r in percent of Vi in km/h, agrees with it within 0.5
    points inside the trials' range, and falls far below it outside (e = 0.06 at 2.6 m/s)."""
    _, model = _model("cognifly-carbon", 0.0)
    assert model.restitution.coeffs == (0.146,)
    assert model.contact_duration_s.coeffs == (0.036,)

    def paper_er(v: float) -> float:
        kmh = 3.6 * v
        return (-3.601 * kmh**2 + 82.013 * kmh - 451.789) / 100.0

    lo, hi = model.restitution.valid_speed_mps
    for v in (lo, model.tested_speed_mps, hi):
        assert paper_er(v) == pytest.approx(model.restitution(v), abs=0.005)
    assert paper_er(3.243) == pytest.approx(0.149, abs=0.001)  # 11.67 km/h: 14.9 % vs 14.6 %
    assert math.sqrt(paper_er(2.6)) < 0.07 < 0.38 < math.sqrt(0.146)


def test_average_force_reproduces_j_over_dt_at_the_tested_speed() -> None:
    # m v (1 + e) / Δt against J/Δt: the same 10 % as the impulse, for the 0° rows
    for key in (k for k in TABLE if k[1] == 0.0):
        airframe, model = _model(*key)
        _, dt, j, _, _ = TABLE[key]
        f = average_force_n(model, airframe.mass_kg, model.tested_speed_mps, "hold")
        assert f == pytest.approx(j / dt, rel=0.10)


def test_body_regions_cover_annex_a() -> None:
    loaded = load_body_regions_with_hash()
    table = loaded.model
    ids = {r.id for r in table.regions}
    assert ids >= {"skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen",
                   "pelvis", "upper_arm", "lower_arm", "hand", "thigh", "lower_leg"}  # fmt: skip
    assert "ISO/TS 15066" in table.standard
    by_id = {r.id: r for r in table.regions}
    assert by_id["chest"].quasi_static_force_n == 140.0
    assert by_id["face"].quasi_static_force_n == 65.0
    for head in ("skull_forehead", "face"):
        assert not by_id[head].transient_permitted
    for r in table.regions:
        if r.transient_permitted:
            assert r.transient_multiplier == 2.0
        lo, hi = r.height_band_m
        assert 0.0 <= lo < hi <= 1.3 * table.reference_height_m
    # the bands, together, cover a standing person from the floor to the top of the head
    assert min(r.height_band_m[0] for r in table.regions) == 0.0
    assert max(r.height_band_m[1] for r in table.regions) >= table.reference_height_m


def test_load_body_regions_default_is_the_shipped_file() -> None:
    assert load_body_regions().regions == load_body_regions_with_hash(None).model.regions
