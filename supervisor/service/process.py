"""The supervisor in its own process: for the demo, the end-to-end bench and tests.

It is started with `subprocess` (`python -m supervisor.cli run --config FILE`), never forked
from a process that has a zenoh session open, and stopped with SIGTERM like a real deployment.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import tomli_w
import zenoh

from supervisor.service.config import FleetConfig
from supervisor.service.probe_procs import free_port as free_port  # re-exported: its old home
from supervisor.wire import keys
from supervisor.zenoh_session import client_config as client_config  # re-exported
from supervisor.zenoh_session import open_session


def write_config(config: FleetConfig, path: Path) -> Path:
    data = config.model_dump(mode="json", exclude_none=True)
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


class SupervisorProcess:
    """`with SupervisorProcess(config) as sp:` runs `fleetsafe run` until the block ends."""

    def __init__(
        self,
        config: FleetConfig,
        log_path: Path | None = None,
        extra_args: Sequence[str] = (),
    ) -> None:
        self.config = config
        self.extra_args = list(extra_args)
        self._tmp = tempfile.TemporaryDirectory(prefix="fleetsafe-")
        self.config_path = write_config(config, Path(self._tmp.name) / "fleet.toml")
        self.log_path = log_path or Path(self._tmp.name) / "supervisor.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self.endpoint = config.zenoh.listen[0] if config.zenoh.listen else ""

    def start(self) -> None:
        self._log = self.log_path.open("wb")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "supervisor.cli",
                "run",
                "--config",
                str(self.config_path),
                *self.extra_args,
            ],
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def open_client(self, timeout_s: float = 20.0) -> zenoh.Session:
        """A client session to the supervisor, retried until it listens; then `wait_ready`."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self.proc is not None and self.proc.poll() is not None:
                raise RuntimeError(f"supervisor exited ({self.proc.returncode}):\n{self.log()}")
            try:
                session = open_session(client_config(self.endpoint))
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"supervisor not listening:\n{self.log()}") from None
                time.sleep(0.1)
        try:
            self.wait_ready(session, max(1.0, deadline - time.monotonic()))
        except BaseException:
            session.close()
            raise
        return session

    def wait_ready(self, session: zenoh.Session, timeout_s: float = 20.0) -> None:
        """Until the status queryable answers (profiles loaded, subscriptions declared)."""
        deadline = time.monotonic() + timeout_s
        key = keys.status(self.config.supervisor_id)
        while time.monotonic() < deadline:
            if self.proc is not None and self.proc.poll() is not None:
                raise RuntimeError(f"supervisor exited ({self.proc.returncode}):\n{self.log()}")
            for reply in session.get(key, timeout=0.5):
                if reply.ok is not None:
                    return
            time.sleep(0.1)
        raise TimeoutError(f"supervisor not ready after {timeout_s} s:\n{self.log()}")

    def status(self, timeout_s: float = 5.0) -> dict[str, Any]:
        """The supervisor's status queryable's reply (an empty dict if it does not answer)."""
        with open_session(client_config(self.endpoint)) as session:
            for reply in session.get(keys.status(self.config.supervisor_id), timeout=timeout_s):
                if reply.ok is not None:
                    result: dict[str, Any] = json.loads(reply.ok.payload.to_bytes())
                    return result
        return {}

    def log(self) -> str:
        try:
            return self.log_path.read_text("utf-8", errors="replace")[-4000:]
        except OSError:
            return ""

    def stop(self, timeout_s: float = 10.0) -> int:
        code = 0
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            code = int(self.proc.returncode)
            self.proc = None
            self._log.close()
        return code

    def __enter__(self) -> SupervisorProcess:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
        self._tmp.cleanup()
