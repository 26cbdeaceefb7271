"""The shim loads on a drone with only the standard library and zenoh; keys and config files."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.shim import cli, config
from supervisor.shim.keys import KeyFileError, load_key, parse_key, write_key_file
from tests.shim.shim_testkit import REPO

FORBIDDEN = ("numpy", "pydantic", "scipy", "mcap", "google.protobuf", "rerun", "pymavlink")
SHIM_MODULES = (
    "envelope", "keys", "watchdog", "autopilot", "px4", "node", "config", "cli", "stop_obey"
)  # fmt: skip


def test_shim_imports_nothing_heavy() -> None:
    code = (
        "import json, sys\n"
        f"for m in {SHIM_MODULES!r}: __import__('supervisor.shim.' + m)\n"
        "import supervisor.cli\n"
        "supervisor.cli.build_parser(['shim'])\n"
        "fleetsafe = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('supervisor', 'profiles', 'replay'))\n"
        f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r} "
        f"or m in {FORBIDDEN!r})\n"
        "print(json.dumps({'fleetsafe': fleetsafe, 'heavy': heavy}))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=30
    )
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert loaded["heavy"] == []
    outside = [m for m in loaded["fleetsafe"] if not m.startswith("supervisor.shim")]
    # supervisor.zenoh_session: the opener that marks the process as holding a zenoh session
    # (no imports of its own until a session is opened); supervisor.arguments: stdlib only;
    # supervisor.stops: the operator-stop latch and envelopes, stdlib only
    assert outside == [
        "supervisor", "supervisor.arguments", "supervisor.cli", "supervisor.stops",
        "supervisor.stops.envelope", "supervisor.stops.guard", "supervisor.stops.latch",
        "supervisor.zenoh_session",
    ]  # fmt: skip


def test_key_file_formats_and_permissions(tmp_path: Path) -> None:
    key = bytes(range(32))
    hex_file = tmp_path / "hex.key"
    write_key_file(hex_file, key)
    assert load_key(hex_file) == key
    assert (hex_file.stat().st_mode & 0o777) == 0o600
    raw_file = tmp_path / "raw.key"
    raw_file.write_bytes(b"\x00\xff" * 16)
    raw_file.chmod(0o600)
    assert load_key(raw_file) == b"\x00\xff" * 16
    raw_file.chmod(0o644)
    with pytest.raises(KeyFileError, match="chmod 600"):
        load_key(raw_file)
    assert load_key(raw_file, allow_open_permissions=True) == b"\x00\xff" * 16
    with pytest.raises(KeyFileError, match="at least 16"):
        parse_key(b"abcd\n")
    with pytest.raises(KeyFileError):
        load_key(tmp_path / "missing.key")
    with pytest.raises(FileExistsError):
        write_key_file(hex_file, key)  # provisioning never overwrites a key


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(argv)


def test_config_file_then_flags(tmp_path: Path) -> None:
    shim_toml = tmp_path / "shim.toml"
    shim_toml.write_text(
        '[shim]\ndrone_id = "d7"\nkey_files = ["keys/d7.key"]\nttl_ms = 200\ntick_hz = 25\n'
        'autopilot = "px4"\n[shim.zenoh]\nmode = "client"\nconnect = ["tcp/10.0.0.2:7447"]\n'
    )
    s = config.from_args(parse("--config", str(shim_toml), "--tick-hz", "30"))
    assert s.drone_id == "d7" and s.key_files == [str(tmp_path / "keys/d7.key")]
    assert s.ttl_ms == 200 and s.tick_hz == 30 and s.autopilot == "px4"
    assert s.zenoh.mode == "client" and s.zenoh.connect == ["tcp/10.0.0.2:7447"]
    assert s.watchdog_config().ttl_ns == 200_000_000
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(
        '[[drones]]\nid = "a"\nkey_file = "/etc/fleetsafe/keys/a.key"\n'
        '[[drones]]\nid = "b"\nkey_file = "/etc/fleetsafe/keys/b.key"\n'
    )
    s = config.from_args(parse("--config", str(fleet), "--drone-id", "b"))
    assert s.key_files == ["/etc/fleetsafe/keys/b.key"]
    bad = tmp_path / "bad.toml"
    bad.write_text('[shim]\ndrone_id = "x"\nttl = 3\n')
    with pytest.raises(ValueError, match="unknown shim setting"):
        config.from_args(parse("--config", str(bad)))


def test_cli_refuses_to_start_without_a_usable_key(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert cli.run(parse("--drone-id", "d1")) == 2
    assert "no key file" in capsys.readouterr().err
    open_key = tmp_path / "d1.key"
    open_key.write_text("ab" * 32)
    open_key.chmod(0o644)
    assert cli.run(parse("--drone-id", "d1", "--key-file", str(open_key))) == 2
    assert "chmod 600" in capsys.readouterr().err
