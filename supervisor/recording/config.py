"""`RecorderConfig`: the fleet config's `[recording]` section, validated and frozen."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Annotated, Literal

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from pydantic import BaseModel, ConfigDict, Field

from supervisor.recording.signing import PEM_PRIVATE, load_private_key

MIN_KEY_BYTES = 16
DecisionRecords = Literal["per_batch", "per_drone"]
InputRecords = Literal["per_batch", "per_input"]


class RecorderConfig(BaseModel):
    """Field meanings: docs/recording.md ("Recorder config")."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    directory: Path | None = None  # unset: record nothing (the service attaches no recorder)
    file_prefix: str = Field(default="fleetsafe", pattern=r"^[A-Za-z0-9_\-]+$")
    # Small chunks and a periodic flush bound what a SIGKILL loses (mcap's default 1 MiB
    # chunk would hold minutes of a small fleet's records in memory).
    chunk_size_bytes: Annotated[int, Field(ge=4096, le=16 * 2**20)] = 64 * 1024
    flush_interval_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    # fsync after every flush: survives power loss too, at the cost of a disk sync per flush.
    fsync: bool = False
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    # MCAP message indexes (one record per channel per chunk, listing its messages' offsets):
    # optional in MCAP, used by readers only to skip chunks without a topic they filter on. With
    # three channels per drone nearly every message has an index record of its own, which
    # doubles the writer's cost per message; the chunk index (seeking by time) stays.
    message_index: bool = False
    # How decisions are logged: "per_batch", one `Decisions` record of columns per decision
    # batch on /fleetsafe/decisions (a few µs of the writer per row); "per_drone", one
    # `Decision` record per row on the drone's /drone/<id>/decision channel (~20 µs per row,
    # issue 20; a viewer without fleetsafe can then plot one drone's decisions). The audit,
    # replay and viewers read both, with the same results.
    decision_records: DecisionRecords = "per_batch"
    # How applied poses and commands are logged: "per_batch", each run of consecutive poses,
    # and of consecutive commands (an iteration's), as one `Poses` or `Commands` record of
    # columns on /fleetsafe/poses and /fleetsafe/commands; "per_input", one `Pose` or
    # `VelocityCommand` record per input on the drone's /drone/<id>/pose and .../cmd_vel
    # channels (a viewer without fleetsafe can then plot one drone's inputs). The audit,
    # replay, `fleetsafe play` and the viewers read both, with the same results.
    input_records: InputRecords = "per_batch"
    rotate_max_bytes: Annotated[int, Field(ge=64 * 1024)] = 256 * 2**20
    rotate_max_duration_s: Annotated[float, Field(gt=0.0)] = 3600.0
    # Records waiting for the writer; beyond this, records are dropped and counted.
    queue_max_records: Annotated[int, Field(ge=16)] = 65536
    # Where the service's writer runs: "process" (its own process, so the log's encoding never
    # holds the decision process's interpreter; restarted if it dies) or "thread".
    writer: Literal["process", "thread"] = "process"
    # Checkpoint signing: an Ed25519 private key (PEM, from `fleetsafe keys new`), or an
    # HMAC-SHA256 key (hex or raw); either file mode 600. The HMAC key is named here.
    signing_key_file: Path | None = None
    signing_key_id: str = ""
    allow_open_key_permissions: bool = False

    def key_id(self) -> str:
        if self.signing_key_file is None:
            return ""
        return self.signing_key_id or self.signing_key_file.name

    def load_signing_key(self) -> bytes | Ed25519PrivateKey | None:
        """The checkpoint signing key: an Ed25519 private key (a PEM file), HMAC key bytes
        (any other file), or None when signing is off. Raises ValueError."""
        if self.signing_key_file is None:
            return None
        try:
            head = self.signing_key_file.read_bytes()[:64]
        except OSError as exc:
            raise ValueError(f"{self.signing_key_file}: {exc.strerror or exc}") from exc
        if head.lstrip().startswith(PEM_PRIVATE):
            return load_private_key(self.signing_key_file, self.allow_open_key_permissions)
        return read_key_file(self.signing_key_file, self.allow_open_key_permissions)


def read_key_file(path: Path, allow_open_permissions: bool = False) -> bytes:
    """A key file holds the key as hex (whitespace ignored) or as raw bytes."""
    try:
        mode = path.stat().st_mode
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror or exc}") from exc
    if not allow_open_permissions and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{path}: readable by group or others (mode {stat.S_IMODE(mode):o})")
    text = data.strip()
    try:
        key = bytes.fromhex(text.decode("ascii")) if text else b""
    except (UnicodeDecodeError, ValueError):
        key = data
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f"{path}: key is {len(key)} bytes; at least {MIN_KEY_BYTES} required")
    return key


def write_key_file(path: Path, key: bytes) -> None:
    """Provisioning and tests: the key as hex in a new mode-600 file."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
