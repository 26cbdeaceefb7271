"""The put probe (docs/service.md, "The ninth round") runs by its path: figures printed, never
asserted."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import supervisor.service
from tests.service.probe_imports import non_stdlib_imports

PROBE = Path(supervisor.service.__file__).parent / "put_probe.py"


def test_probe_imports_nothing_of_fleetsafe() -> None:
    assert non_stdlib_imports(PROBE) == {"zenoh"}


def test_an_unknown_variant_is_refused() -> None:
    out = subprocess.run([sys.executable, str(PROBE), "--variant", "pub+fast"],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 2
    assert "'pub+fast': fast not one of pub, ke, str" in out.stderr


@pytest.mark.slow
def test_the_probe_times_puts_that_reach_a_subscriber_under_load() -> None:
    out = subprocess.run(
        [sys.executable, str(PROBE), "--variant", "pub+sub+load", "--seconds", "0.5"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    m = re.fullmatch(
        r"pub\+sub\+load: (\d+) ns of CPU per put over (\d+) puts; this thread (\d+) ms of CPU; "
        r"(\d+) inputs taken",
        out.stdout.strip(),
    )
    assert m is not None, out.stdout
    per_put_ns, puts, _, taken = map(int, m.groups())
    assert per_put_ns > 0 and puts > 0 and puts % 250 == 0
    assert taken > 0  # the load process's commands reached the ring
