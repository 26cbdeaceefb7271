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
    assert f"{f}: drones[0].ros_namespace: required when codec = 'ros2'" in text


def test_unknown_fields_and_duplicates_refused() -> None:
    with pytest.raises(ConfigError, match=r"^<config>: timeouts\.pose: unknown field \(a typo"):
        parse_config({"timeouts": {"pose": 1.0}})
    with pytest.raises(ConfigError) as exc:
        parse_config({"drones": [{"id": "a"}, {"id": "b"}, {"id": "a"}]}, "fleet.toml")
    assert str(exc.value) == "fleet.toml: drones[2].id: 'a' is also drones[0].id"  # no dump


def test_recording_typo_is_one_line_with_file_and_field(tmp_path: Path) -> None:
    f = tmp_path / "fleet.toml"
    f.write_text('[recording]\ndirectory = "logs"\nchunk_size = 4096\n')
    with pytest.raises(ConfigError) as exc:
        load_config(f)
    assert str(exc.value) == (
        f"{f}: recording.chunk_size: unknown field (a typo? every field is in docs/recording.md)"
    )
    f.write_text("[recording]\nchunk_size_bytes = 1\n")
    with pytest.raises(ConfigError, match=r"recording\.chunk_size_bytes: Input should be greater"):
        load_config(f)


@pytest.mark.parametrize(
    ("field", "endpoint", "why"),
    [
        ("listen", "127.0.0.1:7447", "expected <protocol>/<address>"),
        ("listen", "tcp/127.0.0.1", "tcp needs <host>:<port>"),
        ("connect", "tcp/host:99999", "port in [0, 65535]"),
        ("connect", "tpc/127.0.0.1:7447", "unknown protocol 'tpc'"),
    ],
)
def test_bad_endpoint_names_the_field_not_zenoh(field: str, endpoint: str, why: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_config({"zenoh": {field: ["tcp/127.0.0.1:7447", endpoint]}}, "fleet.toml")
    text = str(exc.value)
    assert text.startswith(f"fleet.toml: zenoh.{field}[1]: ") and why in text, text
    assert "\n" not in text and ".rs" not in text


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
