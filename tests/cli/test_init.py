"""`fleetsafe init`: the starter files load as written and nothing is overwritten silently."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from supervisor.cli import main as cli
from supervisor.service.config import load_config
from supervisor.service.main import check_key_files
from supervisor.shim.config import ShimSettings, load_file
from supervisor.shim.keys import load_key


def test_init_writes_a_fleet_that_loads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    site = tmp_path / "site"
    assert cli(["init", str(site), "--drones", "4", "--source", "cam-7"]) == 0
    text = (site / "fleet.toml").read_text()
    assert text.count("# ") > 20  # commented: what each field means
    config = load_config(site / "fleet.toml")
    assert [d.id for d in config.drones] == ["d1", "d2", "d3", "d4"]
    assert [s.id for s in config.sources] == ["cam-7"]
    assert all(d.key_file is None for d in config.drones)
    assert "next: fleetsafe run --config" in capsys.readouterr().out


def test_init_with_shim_and_acl(tmp_path: Path) -> None:
    assert cli(["init", str(tmp_path), "--shim", "--acl"]) == 0
    config = load_config(tmp_path / "fleet.toml")
    check_key_files(config, "fleet.toml")  # every key loads: mode 600, long enough
    for drone in config.drones:
        assert drone.key_file is not None
        assert stat.S_IMODE(drone.key_file.stat().st_mode) == 0o600
        settings = ShimSettings(drone_id=drone.id)
        load_file(settings, str(tmp_path / f"shim-{drone.id}.toml"))
        settings.validate()
        assert settings.key_files == [str(drone.key_file)]
        assert load_key(settings.key_files[0]) == load_key(drone.key_file)
        assert settings.zenoh.connect == ["tcp/127.0.0.1:7447"]
    assert "access_control" in (tmp_path / "acl.json5").read_text()
    assert (tmp_path / "credentials" / "usrpwd.dictionary").is_file()


def test_init_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli(["init", str(tmp_path)]) == 0
    (tmp_path / "fleet.toml").write_text("# mine\n")
    capsys.readouterr()
    assert cli(["init", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetsafe init: ") and "exists (pass --force" in err
    assert (tmp_path / "fleet.toml").read_text() == "# mine\n"
    assert cli(["init", str(tmp_path), "--force"]) == 0
    assert (tmp_path / "fleet.toml").read_text() != "# mine\n"
