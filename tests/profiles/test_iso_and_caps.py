"""ISO/TS 15066 transient model and the force caps, against numbers worked out by hand."""

from __future__ import annotations

import pytest

from profiles.loading import load_airframe, load_body_regions, load_policy
from profiles.models import ForceMetric, ImpactModelKind
from profiles.physics import (
    bench_force_cap,
    bench_force_n,
    force_cap,
    force_cap_table,
    force_limit_n,
    iso_force_cap,
    iso_transient_speed_mps,
    reduced_mass_kg,
)


def test_iso_transient_carbon_cognifly_chest_by_hand() -> None:
    # Carbon Cognifly m_R = 0.27 kg (table), chest m_H = 40 kg, K = 25 N/mm, F = 140 N:
    #   μ = (1/40 + 1/0.27)^-1 = (0.025 + 3.703704)^-1 = 1/3.728704 = 0.268190 kg
    #   k = 25 N/mm = 25 000 N/m;  μ·k = 6704.75 kg²/s²;  sqrt(μ·k) = 81.8825 kg/s
    #   v = F / sqrt(μ·k) = 140 / 81.8825 = 1.70977 m/s
    # With the transient multiplier (280 N): 3.41953 m/s. At the paper's 0.25 kg:
    #   μ = 1/(0.025 + 4) = 0.248447 kg, sqrt(μ·k) = 78.8104, v = 1.77641 m/s.
    airframe = load_airframe("cognifly-carbon")
    chest = load_body_regions().regions[load_body_regions().index("chest")]
    assert reduced_mass_kg(40.0, 0.27) == pytest.approx(0.268190, abs=1e-6)
    v = iso_transient_speed_mps
    assert v(140.0, airframe.mass_kg, chest, "free") == pytest.approx(1.70977, 1e-5)
    assert v(280.0, airframe.mass_kg, chest, "free") == pytest.approx(3.41953, 1e-5)
    assert v(140.0, 0.25, chest, "free") == pytest.approx(1.77641, 1e-5)


# Clamped against free, worked by hand for the carbon Cognifly (m_R = 0.27 kg) at the
# quasi-static limits (default policy: clamped, no transient multiplier):
#   hand  m_H = 0.6 kg, K = 75 N/mm, F = 140 N
#     free:    μ = (1/0.6 + 1/0.27)^-1 = 1/5.370370 = 0.186207 kg; μk = 13965.5; sqrt = 118.176
#              v = 140/118.176 = 1.18467 m/s
#     clamped: m_R k = 0.27·75000 = 20250; sqrt = 142.302; v = 140/142.302 = 0.98382 m/s
#   neck  m_H = 1.2 kg, K = 50 N/mm, F = 150 N
#     free:    μ = 1/(0.833333 + 3.703704) = 0.220408 kg; μk = 11020.4; sqrt = 104.978
#              v = 150/104.978 = 1.42887 m/s
#     clamped: 0.27·50000 = 13500; sqrt = 116.190; v = 150/116.190 = 1.29099 m/s (-9.6 %)
#   chest m_H = 40 kg, K = 25 N/mm, F = 140 N
#     free:    1.70977 m/s (above);  clamped: 0.27·25000 = 6750; sqrt = 82.1584;
#              v = 140/82.1584 = 1.70403 m/s (a heavy torso barely recoils: -0.3 %)
HAND_NECK_CHEST = {
    "hand": (1.18467, 0.98382),
    "neck": (1.42887, 1.29099),
    "chest": (1.70977, 1.70403),
}


@pytest.mark.parametrize("region_id", sorted(HAND_NECK_CHEST))
def test_clamped_and_free_iso_caps_by_hand(region_id: str) -> None:
    airframe = load_airframe("cognifly-carbon")
    regions = load_body_regions()
    region = regions.regions[regions.index(region_id)]
    free_mps, clamped_mps = HAND_NECK_CHEST[region_id]
    f = region.quasi_static_force_n
    assert iso_transient_speed_mps(f, 0.27, region, "free") == pytest.approx(free_mps, abs=1e-5)
    assert iso_transient_speed_mps(f, 0.27, region, "clamped") == pytest.approx(
        clamped_mps, abs=1e-5
    )
    # through the policy: the default is clamped, and its card binds on the ISO cap
    default = load_policy("default")
    assert default.contact == "clamped" and not default.transient_contact
    for contact, expected in (("free", free_mps), ("clamped", clamped_mps)):
        policy = default.model_copy(update={"contact": contact})
        cap = iso_force_cap(airframe, region, force_limit_n(region, policy), policy.contact)
        assert cap.speed_mps == pytest.approx(expected, abs=1e-5)
        table = force_cap_table(airframe, regions, policy)
        r = table.region_ids.index(region_id)
        assert table.speed_mps[0, r] == pytest.approx(expected, abs=1e-5)  # ISO binds at 0°
        assert table.caps[0][r].model_kind == ImpactModelKind.ISO


def test_clamped_contact_refuses_the_transient_multiplier(tmp_path) -> None:
    from profiles.loading import ProfileError

    text = tmp_path / "p.toml"
    text.write_text('id = "p"\ncontact = "clamped"\ntransient_contact = true\n')
    with pytest.raises(ProfileError) as info:
        load_policy(text)
    assert info.value.field == "transient_contact" and "free contact" in info.value.reason
    zone = (
        'id = "z"\ncontact = "clamped"\n[[zones]]\nid = "a"\n'
        "polygon_xy_m = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]\n"
        "[zones.overrides]\ntransient_contact = true\n"
    )
    text.write_text(zone)
    with pytest.raises(ProfileError) as info:
        load_policy(text)
    assert info.value.field == "zones[0].overrides.transient_contact"
    # free contact may use it, in a zone too
    text.write_text(
        zone.replace("transient_contact = true", 'transient_contact = true\ncontact = "free"')
    )
    assert load_policy(text).zones[0].overrides.contact == "free"


def _setup(policy_id: str = "paper-validation"):
    regions = load_body_regions()
    return load_airframe("cognifly-carbon"), regions, load_policy(policy_id)


def test_paper_example_caps() -> None:
    airframe, regions, policy = _setup()
    chest = regions.regions[regions.index("chest")]
    model0 = airframe.impact_models[0]
    f_star = force_limit_n(chest, policy)
    assert f_star == 140.0
    # Average metric: inside the trials' range F_avg = 0.27·v·(1 + sqrt(0.146))/0.036 stays
    # near 33 N; beyond it the elastic bound F = 2 m v / Δt = 15 v N reaches 140 N only at
    # 9.33 m/s > v_max: never reached.
    avg = bench_force_cap(model0, airframe, policy, f_star)
    assert avg.bound == "never_reached" and avg.speed_mps == airframe.max_speed_mps
    assert avg.extrapolated
    # Peak metric: below the trials' range (3.209-3.277 m/s) the elastic rule gives
    # F_peak = 3.323 · 2 · 0.27 · v / 0.036 = 49.85 v N, which is 140 N at 2.8087 m/s.
    peak_policy = policy.model_copy(update={"force_metric": ForceMetric.PEAK})
    peak = bench_force_cap(model0, airframe, peak_policy, f_star)
    assert peak.speed_mps == pytest.approx(140 * 0.036 / (2 * 0.27 * 3.323), abs=1e-6)
    assert peak.extrapolated and not peak.at_fit_edge
    iso = iso_force_cap(airframe, chest, f_star, policy.contact)
    assert iso.model_kind == ImpactModelKind.ISO and iso.speed_mps == pytest.approx(1.70977, 1e-5)
    minimum = force_cap(model0, airframe, chest, peak_policy.model_copy(
        update={"impact_model": ImpactModelKind.MIN}))  # fmt: skip
    assert minimum == iso


def test_bench_cap_is_on_the_safe_side_of_f_star() -> None:
    airframe, regions, policy = _setup("default")
    for model in airframe.impact_models:
        for region in regions.regions:
            f_star = force_limit_n(region, policy)
            cap = bench_force_cap(model, airframe, policy, f_star)
            f = bench_force_n(model, airframe.mass_kg, cap.speed_mps, policy.force_metric)
            assert f <= f_star * (1 + 1e-9)
            if cap.bound == "root":  # and F* is really reached just above the cap
                f_up = bench_force_n(
                    model, airframe.mass_kg, cap.speed_mps + 2e-3, policy.force_metric
                )
                assert f_up >= f_star


def test_force_cap_table_shape_and_order() -> None:
    airframe, regions, policy = _setup("default")
    table = force_cap_table(airframe, regions, policy)
    assert table.speed_mps.shape == (2, len(regions.regions))
    assert list(table.tilts_deg) == [0.0, 45.0]
    assert table.region_ids == tuple(r.id for r in regions.regions)
    assert not table.speed_mps.flags.writeable


def test_impact_models_are_sorted_by_tilt() -> None:
    airframe = load_airframe("cognifly-carbon")
    swapped = type(airframe).model_validate(
        {**airframe.model_dump(), "impact_models": [m.model_dump() for m in
                                                    reversed(airframe.impact_models)]}
    )  # fmt: skip
    assert [m.tilt_deg for m in swapped.impact_models] == [0.0, 45.0]


def test_transient_multiplier_only_where_permitted() -> None:
    airframe, regions, policy = _setup("paper-validation")
    on = policy.model_copy(update={"transient_contact": True, "safety_factor": 2.0})
    by_id = {r.id: r for r in regions.regions}
    assert force_limit_n(by_id["chest"], on) == 140.0  # 140 · 2 / 2
    assert force_limit_n(by_id["face"], on) == 32.5  # head: no transient doubling, 65 / 2
    iso = iso_force_cap(airframe, by_id["chest"], force_limit_n(by_id["chest"], on), "free")
    assert iso.speed_mps == pytest.approx(1.70977, 1e-5)
    transient = policy.model_copy(update={"transient_contact": True})
    chest_280 = iso_force_cap(
        airframe, by_id["chest"], force_limit_n(by_id["chest"], transient), "free"
    )
    assert chest_280.speed_mps == pytest.approx(3.41953, 1e-5)


@pytest.mark.parametrize("airframe_id", ["cognifly-carbon", "dji-avata", "flywoo-flylens"])
def test_vectorized_force_grid_is_the_scalar_model_bit_for_bit(airframe_id: str) -> None:
    """The caps' bracketing grid is evaluated at once (issue 17: a fast card); every element
    must be the scalar `bench_force_n` exactly, or the caps (and the core's tables) move."""
    import numpy as np

    from profiles.physics import bench_force_grid_n

    airframe = load_airframe(airframe_id)
    grid = np.linspace(0.0, airframe.max_speed_mps, 4001)
    for model in airframe.impact_models:
        for metric in ForceMetric:
            for rule in ("elastic", "hold"):
                vec = bench_force_grid_n(model, airframe.mass_kg, grid, metric, rule)
                one = [bench_force_n(model, airframe.mass_kg, float(v), metric, rule) for v in grid]
                assert np.array_equal(vec, np.array(one)), (model.tilt_deg, metric, rule)
