"""generator_probe.py, the README's plain-zenoh generator, runs end to end against fleetsafe's
bare relay; what it measures is printed in docs, never asserted here."""

import json
import subprocess
import sys

from supervisor.service import generator_probe
from supervisor.service.bench import free_port
from tests.service.probe_imports import non_stdlib_imports

PROBE = generator_probe.__file__


def test_probe_imports_nothing_of_fleetsafe() -> None:
    assert non_stdlib_imports(PROBE) == {"zenoh"}


def test_probe_against_the_bare_relay() -> None:
    """Run by its path, as the README says: each put variant's commands come back relayed, the
    figures are one JSON line."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    relay = subprocess.Popen(
        [sys.executable, "-m", "supervisor.service.bench_relay", "--listen", endpoint,
         "--drones", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert relay.stdout is not None and relay.stdout.readline().strip() == "relay ready"
        for put in ("pub", "pub+in", "str"):
            out = subprocess.run(
                [sys.executable, PROBE, "--connect", endpoint, "--drones", "5", "--seconds",
                 "0.5", "--warm-s", "0.5", "--put", put],
                capture_output=True, text=True, timeout=60,
            )  # fmt: skip
            assert out.returncode == 0, out.stderr
            r = json.loads(out.stdout.strip().splitlines()[-1])
            assert r["put"] == put and r["drones"] == 5 and r["sent"] > 0
            assert set(r["bindings"]) == {"relayed"} and 0 < r["bindings"]["relayed"] <= r["sent"]
            assert r["answered"] == round(r["bindings"]["relayed"] / r["sent"], 4)
    finally:
        relay.terminate()
        relay.communicate(timeout=10)  # and its pipes closed


def test_probe_says_in_one_line_what_zenoh_refused() -> None:
    for endpoint in ("nonsense", "tcp/127.0.0.1:1"):  # malformed; nobody listening
        out = subprocess.run(
            [sys.executable, PROBE, "--connect", endpoint, "--drones", "2", "--seconds", "0.1"],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert out.returncode == 2 and "Traceback" not in out.stderr
        assert out.stderr.startswith("generator_probe: zenoh refused:"), out.stderr
