"""Per-drone key files: provisioned on the drone, named in config, never in the repository.

A key file holds either the key as hex (64 hex digits for 32 bytes; surrounding whitespace and a
trailing newline are ignored) or the raw key bytes. Keys shorter than 16 bytes are refused, and so
is a file that its group or others can read (like ssh does), unless explicitly allowed.
"""

from __future__ import annotations

import os
import stat
import string
from pathlib import Path

MIN_KEY_BYTES = 16
_HEX = frozenset(string.hexdigits)


class KeyFileError(ValueError):
    """A key file that cannot be used."""


def parse_key(data: bytes) -> bytes:
    """The key held in a key file's contents: hex if it is all hex digits, raw bytes otherwise."""
    text = data.strip()
    if text and len(text) % 2 == 0 and all(chr(c) in _HEX for c in text):
        key = bytes.fromhex(text.decode("ascii"))
    else:
        key = data
    if len(key) < MIN_KEY_BYTES:
        raise KeyFileError(f"key is {len(key)} bytes; at least {MIN_KEY_BYTES} are required")
    return key


def load_key(path: str | os.PathLike[str], *, allow_open_permissions: bool = False) -> bytes:
    """Read one key file. Raises KeyFileError if it is missing, too open or too short."""
    p = Path(path)
    try:
        mode = p.stat().st_mode
        data = p.read_bytes()
    except OSError as exc:
        raise KeyFileError(f"{p}: {exc.strerror or exc}") from exc
    if not allow_open_permissions and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyFileError(
            f"{p}: readable by group or others (mode {stat.S_IMODE(mode):o}); chmod 600"
        )
    try:
        return parse_key(data)
    except KeyFileError as exc:
        raise KeyFileError(f"{p}: {exc}") from exc


def load_keys(paths: list[str], *, allow_open_permissions: bool = False) -> list[bytes]:
    """Every accepted key (the current one first, then any being rotated in or out)."""
    return [load_key(p, allow_open_permissions=allow_open_permissions) for p in paths]


def write_key_file(path: str | os.PathLike[str], key: bytes) -> None:
    """Write `key` as hex to a new file created with mode 600 (provisioning and tests)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(key.hex() + "\n")
