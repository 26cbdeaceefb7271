"""The shim starts from a zenoh JSON5 file (TLS, user/password, lease) with its flags on top."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from supervisor.shim.cli import add_arguments
from supervisor.shim.config import from_args


def _args(argv: list[str]):
    import argparse

    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(argv)


def test_zenoh_config_file_is_the_base_and_flags_override(tmp_path: Path) -> None:
    f = tmp_path / "drone-d7.json5"
    f.write_text(
        "{ // the drone's identity toward a secured router\n"
        "  transport: { link: { tx: { lease: 1234 } },\n"
        '               auth: { usrpwd: { user: "drone-d7", password: "s3cret" } } },\n'
        '  connect: { endpoints: ["tcp/127.0.0.1:1"] },\n'
        "}\n"
    )
    args = _args(
        [
            "--drone-id",
            "d7",
            "--insecure-no-auth",
            "--zenoh-config",
            str(f),
            "--connect",
            "tcp/127.0.0.1:2",
            "--zenoh-mode",
            "client",
            "--no-multicast-scouting",
        ]
    )
    conf = from_args(args).zenoh.config()
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 1234
    assert json.loads(conf.get_json("transport/auth/usrpwd/user")) == "drone-d7"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:2"]
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_a_bad_zenoh_config_file_is_refused_with_its_name(tmp_path: Path) -> None:
    f = tmp_path / "broken.json5"
    f.write_text("{ transport: [ }")
    args = _args(["--drone-id", "d7", "--insecure-no-auth", "--zenoh-config", str(f)])
    settings = from_args(args)
    with pytest.raises(zenoh.ZError):
        settings.zenoh.config()
