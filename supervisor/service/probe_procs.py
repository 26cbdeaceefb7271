"""The probes' measuring processes, as `bench fanout` and `bench floor` drive them: each prints
`ready` once declared, and one JSON line of figures when it ends. Standard library only:
floor_compare.py imports this file by its path when it runs without fleetsafe."""

from __future__ import annotations

import json
import socket
import subprocess
from typing import Any


def wait_ready(proc: subprocess.Popen[str], what: str) -> None:
    """Block until `proc` prints `ready`; anything else: kill it and raise with its stderr."""
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    if line != "ready":
        proc.kill()
        _, err = proc.communicate(timeout=10)
        raise RuntimeError(f"{what} did not start ({line!r}):\n{err[-2000:]}")


def json_result(proc: subprocess.Popen[str], what: str, timeout_s: float) -> dict[str, Any]:
    """The last line `proc` printed, as JSON, once it has exited cleanly."""
    out, err = proc.communicate(timeout=timeout_s)
    lines = out.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{what} failed (exit {proc.returncode}):\n{err[-2000:]}")
    result: dict[str, Any] = json.loads(lines[-1])
    return result


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bind to port 0 and release)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
