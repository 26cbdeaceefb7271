from pathlib import Path

import pytest

from supervisor.service.config import ConfigError, load_config, parse_config


def test_embedded_defaults_are_loopback_peer_without_multicast() -> None:
    c = load_config()
    assert c.zenoh.mode == "peer" and c.zenoh.listen[0].startswith("tcp/127.0.0.1:")
    assert c.zenoh.multicast_scouting is False
    assert c.watchdog_hz == 50.0 and c.drones and c.sources


def test_errors_name_file_field_and_range(tmp_path: Path) -> None:
    f = tmp_path / "fleet.toml"
    f.write_text('watchdog_hz = 0.1\n[[drones]]\nid = "a"\ncodec = "ros2"\n')
    with pytest.raises(ConfigError) as exc:
        load_config(f)
    text = str(exc.value)
    assert f"{f}: watchdog_hz: Input should be greater than or equal to 1" in text
    assert "drones.0: Value error, ros_namespace: required when codec = 'ros2'" in text


def test_unknown_fields_and_duplicates_refused() -> None:
    with pytest.raises(ConfigError, match=r"timeouts\.pose: Extra inputs"):
        parse_config({"timeouts": {"pose": 1.0}})
    with pytest.raises(ConfigError, match="duplicate ids"):
        parse_config({"drones": [{"id": "a"}, {"id": "a"}]})


def test_bad_toml_names_file(tmp_path: Path) -> None:
    f = tmp_path / "x.toml"
    f.write_text("drones = [")
    with pytest.raises(ConfigError, match=r"x.toml: not valid TOML"):
        load_config(f)


def test_zenoh_config_file_is_the_base_of_the_session(tmp_path: Path) -> None:
    import json

    from supervisor.service.zenoh_transport import zenoh_config

    z = tmp_path / "sup.json5"
    z.write_text(
        "{ transport: { link: { tx: { lease: 1000 } },"
        ' auth: { usrpwd: { user: "supervisor-sup-1", password: "pw" } } } }'
    )
    f = tmp_path / "fleet.toml"
    f.write_text(
        f'[zenoh]\nmode = "client"\nconnect = ["tcp/127.0.0.1:1"]\nlisten = []\n'
        f'config_file = "{z}"\n'
    )
    conf = zenoh_config(load_config(f).zenoh)
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 1000
    assert json.loads(conf.get_json("transport/auth/usrpwd/user")) == "supervisor-sup-1"
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:1"]
