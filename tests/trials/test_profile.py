"""The built profile loads in the supervisor and gives caps close to the shipped profile.

Campaigns of 8 synthetic trials per paper row are built into profiles, written as TOML and
loaded with `profiles.loading.load_airframe`; their force-cap tables (`force_cap_table`) are
compared with the shipped profile of the same airframe:
- under the default policy (what `fleetsafe run` uses): every 0° cap within 12 %;
- under the bench model alone with "hold" extrapolation: every 0° cap within 15 %, except
  carbon-0° (the shipped E_r is the paper's quadratic, which falls to 0 at 2.6 and 3.7 m/s
  where ours is a constant): median within 15 %, all within 25 %;
- Carbon-45°: the table's J (1.468 N·s) exceeds m·v·(1 + e) (1.056 N·s); the shipped profile
  uses the effective Δt that reproduces the row's measured average and peak force, which is
  what a campaign obeying J = m·v·(1 + e) recovers: within 15 % too.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from profiles.loading import load_airframe, load_body_regions, load_policy
from profiles.models import AirframeProfile, ImpactModelKind, Policy
from profiles.physics import force_cap_table
from profiles.trials.build import build_profile, profile_toml
from profiles.trials.params import FitParams
from tests.trials.campaigns import Synthetic, make_synthetic

AIRFRAMES = {
    "cognifly-bamboo": ["bamboo-0"],
    "cognifly-carbon": ["carbon-0", "carbon-45"],
    "flywoo-flylens": ["flywoo-0"],
    "dji-avata": ["avata-0"],
}


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Synthetic, Path]]:
    out = {}
    for aid, configs in AIRFRAMES.items():
        syn = make_synthetic(tmp_path_factory.mktemp(aid), configs, trials=8, seed=21)
        profile, _ = build_profile(syn.campaign)
        path = syn.manifest.parent / f"{aid}.toml"
        path.write_text(profile_toml(profile, syn.manifest))
        out[aid] = (syn, path)
    return out


def _ratios(built_p: AirframeProfile, shipped: AirframeProfile, policy: Policy) -> np.ndarray:
    regions = load_body_regions()
    a = force_cap_table(built_p, regions, policy).speed_mps
    b = force_cap_table(shipped, regions, policy).speed_mps
    return a / b


def _bench_hold() -> Policy:
    return load_policy("default").model_copy(
        update={"impact_model": ImpactModelKind.BENCH, "extrapolation": "hold"}
    )


@pytest.mark.parametrize("aid", sorted(AIRFRAMES))
def test_built_profile_loads_with_provenance(built, aid: str) -> None:
    syn, path = built[aid]
    prof = load_airframe(path)
    with path.open("rb") as fh:
        assert AirframeProfile.model_validate(tomllib.load(fh)) == prof
    assert prof.id == aid and prof.mass_kg == load_airframe(aid).mass_kg
    assert [m.tilt_deg for m in prof.impact_models] == sorted(
        {r.tilt_deg for r in syn.campaign.results}
    )
    for m in prof.impact_models:
        assert m.provenance.source == str(syn.manifest)
        assert m.provenance.mae is not None and m.n_trials == 8
        assert m.spread is not None and m.spread.contact_duration_sd_s is not None


@pytest.mark.parametrize("aid", sorted(AIRFRAMES))
def test_caps_close_to_the_shipped_profile(built, aid: str) -> None:
    prof, shipped = load_airframe(built[aid][1]), load_airframe(aid)
    default = _ratios(prof, shipped, load_policy("default"))
    hold = _ratios(prof, shipped, _bench_hold())
    assert np.all(np.abs(default[0] - 1) <= 0.12), default[0]
    if aid == "cognifly-carbon":
        assert abs(np.median(hold[0]) - 1) <= 0.15 and np.all(np.abs(hold[0] - 1) <= 0.25)
        assert np.all(np.abs(hold[1] - 1) <= 0.15), hold[1]
    else:
        assert np.all(np.abs(hold[0] - 1) <= 0.15), hold[0]


def test_conservative_profile_caps_are_lower(built, tmp_path: Path) -> None:
    syn, path = built["cognifly-carbon"]
    cons, _ = build_profile(syn.campaign, FitParams(conservative=True))
    out = tmp_path / "cons.toml"
    out.write_text(profile_toml(cons, syn.manifest))
    mean = load_airframe(path)
    policy = _bench_hold()
    r = _ratios(load_airframe(out), mean, policy)
    assert np.all(r <= 1.0 + 1e-9) and np.any(r < 0.95)
    for c, m in zip(cons.impact_models, mean.impact_models, strict=True):
        v = m.tested_speed_mps
        assert c.restitution(v) > m.restitution(v)
        assert c.contact_duration_s(v) < m.contact_duration_s(v)
        assert c.peak_to_average_ratio >= m.peak_to_average_ratio
