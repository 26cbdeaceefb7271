"""`fleetsafe status` where nobody answers. Its reads of a running supervisor are tested in
tests/recording/test_writer_process.py, its ordinary mistakes in tests/cli/test_bad_arguments.py."""

import json
import subprocess
import sys

import zenoh

from supervisor.service.process import free_port


def _status(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "status", *argv],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip


def test_no_supervisor_on_the_network_is_exit_status_1_with_one_line() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf):  # a zenoh node with no supervisor behind it
        out = _status("--connect", endpoint, "--wait-s", "0.3")
    assert out.returncode == 1
    assert out.stderr.strip() == (
        f"fleetsafe status: no supervisor answered on {endpoint} within 0.3 s"
    )
    assert out.stdout == ""
