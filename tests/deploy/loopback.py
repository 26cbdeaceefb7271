"""Real processes on loopback for the deployment and fault tests: ports, processes, sessions.

Processes are started with subprocess (never a fork of a process holding a zenoh session); each
one's stdout lines are collected by a reader thread so a test can wait for `ready` with a bound.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import zenoh

from supervisor.deploy import zenoh_documents as docs

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    """A child process whose stdout lines are queued as they come. Every Proc still running
    when a test ends is stopped by the `conftest.py` fixture (`stop_leftovers`)."""

    started: ClassVar[list[Proc]] = []

    def __init__(self, args: Sequence[str], log_path: Path, stdin: bool = False) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO))
        with log_path.open("w") as log:
            self.popen = subprocess.Popen(
                [sys.executable, *args],
                cwd=REPO,
                env=env,
                stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=log,
                text=True,
            )
        self.log_path = log_path
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.history: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        Proc.started.append(self)

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)  # end of output: the process exited

    def next_line(self, predicate: Callable[[str], bool], timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                self.lines.put(None)
                raise RuntimeError(f"process exited; stderr: {self.stderr()[-800:]}")
            self.history.append(line)
            if predicate(line):
                return line
        raise TimeoutError(f"no such line in {timeout_s} s; stderr: {self.stderr()[-800:]}")

    def next_event(self, event: str, timeout_s: float) -> dict[str, Any]:
        line = self.next_line(lambda s: s.startswith("{") and f'"{event}"' in s, timeout_s)
        return dict(json.loads(line))

    def stderr(self) -> str:
        return self.log_path.read_text() if self.log_path.exists() else ""

    def signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def stop(self, timeout_s: float = 20.0) -> int:
        """SIGTERM (SIGCONT first, in case it is stopped), wait, kill if it hangs. The wait
        allows for zenoh's own close timeout (~10 s: a link that does not answer its close on
        a loaded host, eclipse-zenoh/zenoh#2675) and as much again."""
        self.signal(signal.SIGCONT)
        self.signal(signal.SIGTERM)
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            # where it hangs: `fleetsafe router` dumps its threads' stacks on SIGUSR1
            self.signal(signal.SIGUSR1)
            time.sleep(1.0)
            self.popen.kill()
            code = self.popen.wait(timeout=5.0)
            print(f"{self.log_path.name}: no exit {timeout_s:g} s after SIGTERM; killed. "
                  f"stderr:\n{self.stderr()[-4000:]}")  # fmt: skip
            return code
        finally:
            self._reader.join(timeout=5.0)
            for pipe in (self.popen.stdin, self.popen.stdout):
                if pipe is not None and not pipe.closed:
                    pipe.close()


def start_router(tmp: Path, listen: str | int, *extra: str) -> Proc:
    """`fleetsafe router` on `listen` (an endpoint, or a loopback tcp port), ready."""
    endpoint = f"tcp/127.0.0.1:{listen}" if isinstance(listen, int) else listen
    args = ["-m", "supervisor.cli", "router", "--listen", endpoint, *extra]
    proc = Proc(args, tmp / f"router-{endpoint.rsplit(':', 1)[-1]}.log")
    proc.next_line(lambda s: "ready" in s, 20.0)
    return proc


def client(
    endpoint: str,
    user: str | None = None,
    password: str | None = None,
    tls: docs.TlsFiles | None = None,
    lease_ms: int = docs.DEFAULT_LEASE_MS,
) -> zenoh.Config:
    auth = docs.UserPassword(user, password) if user is not None else None
    return docs.to_config(docs.client_document([endpoint], tls=tls, auth=auth, lease_ms=lease_ms))


def wait_for(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()


def stop_leftovers() -> int:
    """Stop every Proc a test left running (a failure before its own cleanup); how many."""
    left = [p for p in Proc.started if p.popen.poll() is None]
    for p in left:
        p.stop(timeout_s=5.0)
    for p in Proc.started:
        if p.popen.stdout is not None and not p.popen.stdout.closed:
            p._reader.join(timeout=1.0)
            p.popen.stdout.close()
    Proc.started.clear()
    return len(left)


def write_acl(tmp: Path, fleet: Path, *extra: str, creds: Path | None = None) -> Path:
    """Run `fleetsafe acl` on a fleet file: acl.json5 in `tmp`, credentials in `creds`
    (default `tmp/c`). Returns the ACL file's path."""
    from supervisor.cli import main as cli

    out = tmp / "acl.json5"
    creds = creds if creds is not None else tmp / "c"
    argv = ["acl", str(fleet), *extra, "-o", str(out), "--credentials-dir", str(creds)]
    assert cli(argv) == 0, argv
    return out
