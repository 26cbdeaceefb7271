"""Where a profile, policy or body-region reference points, and its bytes (no parsing).

A reference is the id of a file shipped in `profiles/data/` (`"cognifly-carbon"`, `"default"`)
or a path to a TOML file (anything with a path separator or a `.toml` suffix). Kept apart from
`profiles.loading` (which validates with pydantic) so that reading a file's bytes, for its
sha256 or for the safety card's cache key, imports nothing heavy.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

BODY_REGIONS_ID = "body_regions"
KINDS = {"airframe": "airframes", "policy": "policies"}


class NotReadableError(Exception):
    """A reference that names no readable file: (source label, reason)."""

    def __init__(self, source: str, reason: str) -> None:
        super().__init__(f"{source}: {reason}")
        self.source = source
        self.reason = reason


def data_root() -> Traversable:
    return resources.files("profiles").joinpath("data")


def is_path(ref: str | Path) -> bool:
    return isinstance(ref, Path) or "/" in ref or "\\" in ref or ref.endswith(".toml")


def shipped_ids(folder: str) -> list[str]:
    d = data_root().joinpath(folder)
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


def read_ref(ref: str | Path, folder: str | None) -> tuple[bytes, str, str | None]:
    """(bytes, source label, shipped id or None); `NotReadableError` if there is no such file."""
    if is_path(ref):
        path = Path(ref)
        try:
            return path.read_bytes(), str(path), None
        except OSError as exc:
            raise NotReadableError(str(path), f"cannot read file: {exc.strerror}") from exc
    ref = str(ref)
    rel = f"{folder}/{ref}.toml" if folder else f"{ref}.toml"
    item = data_root().joinpath(rel)
    if not item.is_file():
        known = shipped_ids(folder) if folder else [BODY_REGIONS_ID]
        raise NotReadableError(
            f"package:profiles/data/{rel}", f"no shipped file {ref!r}; shipped: {known}"
        )
    return item.read_bytes(), f"package:profiles/data/{rel}", ref
