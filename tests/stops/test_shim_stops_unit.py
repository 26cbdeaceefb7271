"""The shim's stop settings and its pure obedience (`ShimStops`), without zenoh."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from supervisor.shim import cli, config
from supervisor.shim.keys import write_key_file
from supervisor.shim.stop_obey import STOP_HOLD, STOP_LAND, ShimStops
from supervisor.shim.watchdog import Setpoint
from supervisor.stops import envelope as env
from supervisor.stops.guard import StopGuard
from supervisor.stops.latch import LAND, ZONE, Scope
from tests.shim.stop_kit import ZONE_POLYGON, stop_payload

KEY = bytes(range(32))
FLYING = Setpoint((1.0, 0.0, 0.0), 0.1, False, "command", "s1", 1)
MS = 1_000_000


def shim_stops() -> ShimStops:
    guard = StopGuard(env.Verifier({"alice": env.Principal("alice", (KEY,))}))
    return ShimStops("d1", guard)


def test_a_zone_stop_is_obeyed_inside_and_with_a_stale_pose() -> None:
    s = shim_stops()
    zone = Scope(ZONE, "bay", ZONE_POLYGON, (0.0, 3.0))
    s.guard.on_stop(stop_payload(KEY, "z", zone), wall_ns=2**62)
    assert s.override(FLYING, 0, 0).reason == STOP_HOLD  # no pose yet: inside
    assert s.on_pose(b'{"drone_id": "d1", "position_m": [9, 9, 1]}', 0)
    assert s.override(FLYING, 1, 0) is FLYING
    assert s.override(FLYING, 501 * MS, 0).reason == STOP_HOLD  # pose stale: inside
    assert not s.on_pose(b'{"position_m": [1, "x", 1]}', 0) and s.bad_poses == 1
    assert not s.on_pose(b'{"drone_id": "d2", "position_m": [1, 1, 1]}', 0)


def test_a_land_stop_descends_to_the_floor() -> None:
    s = shim_stops()
    s.guard.on_stop(stop_payload(KEY, "l", action=LAND), wall_ns=2**62)
    s.on_pose(b'{"position_m": [1, 1, 1.2]}', 0)
    sp = s.override(FLYING, 1, 0)
    assert sp.reason == STOP_LAND and sp.velocity_mps == (0.0, 0.0, -0.3) and sp.stop_id == "l"
    s.on_pose(b'{"position_m": [1, 1, 0.02]}', 2)
    assert s.override(FLYING, 3, 0).velocity_mps == (0.0, 0.0, 0.0)


def _settings(tmp_path: Path, body: str) -> config.ShimSettings:
    p = tmp_path / "shim.toml"
    p.write_text('[shim]\ndrone_id = "d1"\ninsecure_no_auth = true\n' + body)
    settings = config.ShimSettings(drone_id="d1")
    config.load_file(settings, str(p))
    return settings


def test_operators_and_interlocks_load_from_the_shim_file(tmp_path: Path) -> None:
    write_key_file(tmp_path / "a.key", KEY)
    write_key_file(tmp_path / "door.key", KEY[::-1])
    settings = _settings(
        tmp_path,
        """
[[shim.operators]]
id = "alice"
key_file = "a.key"
[[shim.operators]]
id = "door"
key_file = "door.key"
release = false
[[shim.interlocks]]
id = "door"
scope = "drone"
timeout_ms = 250
""",
    )
    assert settings.operators == [
        ("alice", str(tmp_path / "a.key"), True),
        ("door", str(tmp_path / "door.key"), False),
    ]
    stops = cli._stops(settings, None)
    assert stops is not None
    assert not stops.guard.verifier.principals["door"].may_release
    assert stops.guard.watches["door"].config.scope == Scope("drone", "d1")


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[[shim.operators]]\nid = "a"\n', "id and key_file are required"),
        ('[[shim.operators]]\nid = "a"\nkey_file = "k"\nrole = "x"\n', "id, key_file and release"),
        ('[[shim.operators]]\nid = "a"\nkey_file = "k"\nrelease = "yes"\n', "release: true or"),
        ('[[shim.interlocks]]\nid = "a"\nscope = "zone"\n', "scope: fleet or drone"),
        ('[[shim.interlocks]]\nid = "a"\ntimeout_ms = 0\n', "timeout_ms: in"),
        ('[[shim.interlocks]]\nid = "a"\naction = "pause"\n', "action: hold or land"),
    ],
)
def test_bad_stop_settings_name_the_field(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _settings(tmp_path, body)


def test_an_operator_key_that_is_a_drone_key_is_refused(tmp_path: Path) -> None:
    write_key_file(tmp_path / "d1.key", KEY)
    settings = config.ShimSettings(drone_id="d1", operators=[("a", str(tmp_path / "d1.key"), True)])
    with pytest.raises(ValueError, match="holds a drone key"):
        cli._stops(settings, [KEY])
    settings.interlocks = [{"id": "ghost"}]
    with pytest.raises(ValueError, match="interlock ghost: no key"):
        cli._stops(settings, None)


def test_operator_key_arguments() -> None:
    parser = argparse.ArgumentParser()
    config.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--operator-key", "alice"])


def test_the_fleet_config_s_operators_and_interlocks_are_the_shim_s(tmp_path: Path) -> None:
    write_key_file(tmp_path / "a.key", KEY)
    p = tmp_path / "fleet.toml"
    p.write_text("""
[[drones]]
id = "d1"
[stops]
operators = [
  { id = "alice", key_file = "a.key" },
  { id = "door", key_file = "a.key", release = false },
]
interlocks = [
  { id = "door", scope = "fleet", timeout_s = 0.25 },
  { id = "door", scope = "drone", target = "d2" },
  { id = "door", scope = "zone", target = "bay" },
]
""")
    settings = config.ShimSettings(drone_id="d1")
    config.load_file(settings, str(p))
    assert settings.operators == [
        ("alice", str(tmp_path / "a.key"), True),
        ("door", str(tmp_path / "a.key"), False),
    ]
    assert settings.interlocks == [
        {"id": "door", "scope": "fleet", "action": "hold", "timeout_ms": 250.0}
    ]
