"""Malformed files give one ProfileError naming the file, the field and the allowed range."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from profiles.loading import (
    ProfileError,
    load_airframe,
    load_body_regions,
    load_policy,
)

CARBON = resources.files("profiles").joinpath("data/airframes/cognifly-carbon.toml").read_text()
REGIONS = resources.files("profiles").joinpath("data/body_regions.toml").read_text()
PAPER = resources.files("profiles").joinpath("data/policies/paper-validation.toml").read_text()


def _write(tmp_path: Path, name: str, text: str, old: str, new: str) -> Path:
    assert old in text, f"test fixture drifted: {old!r} not in the shipped file"
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _error(loader, path: Path) -> ProfileError:
    with pytest.raises(ProfileError) as info:
        loader(path)
    err = info.value
    assert err.file == str(path)
    assert str(path) in str(err)
    return err


def test_negative_mass(tmp_path: Path) -> None:
    path = _write(tmp_path, "neg.toml", CARBON, "mass_kg = 0.27", "mass_kg = -0.27")
    err = _error(load_airframe, path)
    assert err.field == "mass_kg"
    assert "greater than 0" in err.reason and "-0.27" in err.reason


def test_restitution_at_or_above_one_inside_the_valid_range(tmp_path: Path) -> None:
    # E_r(v) = 1.05 - (v - 3.24)²: below 1 at the range ends 3.209 and 3.277 m/s, 1.05 at
    # 3.24 m/s inside it
    path = _write(tmp_path, "e.toml", CARBON, "coeffs = [0.146]", "coeffs = [-9.4476, 6.48, -1.0]")
    err = _error(load_airframe, path)
    assert err.field == "impact_models[0].restitution.coeffs"
    assert "[0, 1)" in err.reason and "3.240 m/s" in err.reason


def test_constant_restitution_of_one(tmp_path: Path) -> None:
    path = _write(tmp_path, "e1.toml", CARBON, "coeffs = [0.112]", "coeffs = [1.0]")
    err = _error(load_airframe, path)
    assert err.field == "impact_models[1].restitution.coeffs"
    assert "[0, 1)" in err.reason


def test_zero_contact_duration(tmp_path: Path) -> None:
    path = _write(tmp_path, "dt.toml", CARBON, "coeffs = [0.02755]", "coeffs = [0.0]")
    err = _error(load_airframe, path)
    assert err.field == "impact_models[1].contact_duration_s.coeffs"
    assert "> 0 s" in err.reason


def test_contact_duration_negative_inside_range(tmp_path: Path) -> None:
    # Δt(v) = 0.97 - 0.3 v: positive at 3.209 m/s, negative at 3.277 m/s
    path = _write(tmp_path, "dt2.toml", CARBON, "coeffs = [0.036]", "coeffs = [0.97, -0.3]")
    err = _error(load_airframe, path)
    assert err.field == "impact_models[0].contact_duration_s.coeffs"
    assert "3.277 m/s" in err.reason


def test_unknown_field(tmp_path: Path) -> None:
    path = _write(tmp_path, "typo.toml", CARBON, "radius_m = 0.0", "radius_m = 0.0\nradius_mm = 3")
    err = _error(load_airframe, path)
    assert err.field == "radius_mm"
    assert "unknown field" in err.reason


def test_unknown_nested_field(tmp_path: Path) -> None:
    path = _write(tmp_path, "typo2.toml", CARBON, "f_max_sd_n = 30.0", "f_max_sd = 30.0")
    err = _error(load_airframe, path)
    assert err.field == "impact_models[1].f_max_sd"


def test_bad_toml_names_the_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "bad.toml", CARBON, "max_speed_mps = 8.0", "max_speed_mps = = 8.0")
    line = CARBON.splitlines().index("max_speed_mps = 8.0") + 1
    err = _error(load_airframe, path)
    assert err.line == line
    assert f"{path}:{line}:" in str(err)
    assert "invalid TOML" in err.reason


def test_reversed_valid_range(tmp_path: Path) -> None:
    path = _write(tmp_path, "rev.toml", CARBON, "valid_speed_mps = [2.874, 2.987]",
                  "valid_speed_mps = [2.987, 2.874]")  # fmt: skip
    err = _error(load_airframe, path)
    assert err.field == "impact_models[1].restitution.valid_speed_mps"
    assert "low < high" in err.reason


def test_body_region_transient_multiplier_where_not_permitted(tmp_path: Path) -> None:
    old = "transient_permitted = false          # head: no transient contact permitted\n" \
          "transient_multiplier = 1.0"  # fmt: skip
    path = _write(tmp_path, "regions.toml", REGIONS, old,
                  "transient_permitted = false\ntransient_multiplier = 2.0")  # fmt: skip
    err = _error(load_body_regions, path)
    assert err.field == "regions[0].transient_multiplier"
    assert "1.0" in err.reason


def test_policy_out_of_range_and_unknown_region(tmp_path: Path) -> None:
    path = _write(tmp_path, "sf.toml", PAPER, "safety_factor = 1.0", "safety_factor = 0.5")
    err = _error(load_policy, path)
    assert err.field == "safety_factor" and "greater than or equal to 1" in err.reason
    path = _write(tmp_path, "reg.toml", PAPER, 'region = "chest"', 'region = "elbow"')
    err = _error(load_policy, path)
    assert err.field == "region_selection.region" and "elbow" in err.reason


def test_policy_bad_enum(tmp_path: Path) -> None:
    path = _write(tmp_path, "m.toml", PAPER, 'force_metric = "average"', 'force_metric = "mean"')
    err = _error(load_policy, path)
    assert err.field == "force_metric" and "'peak' or 'average'" in err.reason


def test_unknown_shipped_id_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match=r"shipped: .*cognifly-carbon"):
        load_airframe("cognifly-titanium")
    err = _error(load_airframe, tmp_path / "absent.toml")
    assert "cannot read" in err.reason


def test_profile_error_is_a_value_error() -> None:
    assert issubclass(ProfileError, ValueError)
