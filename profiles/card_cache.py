"""A cache of rendered safety cards, keyed by what a card is a function of.

A card (`fleetsafe caps`) is a pure function of the bytes of the airframe profile, the policy
and the body-region table, of the card's options, and of the code that computes it. Its key is
the sha256 of all of these: the files' bytes as read (`profiles.locate`, no parsing), the
options, the fleetsafe version, and the bytes of every module of the `profiles` package (the
physics, the models and the card itself), so an edited file, another option or another
version of the code is a different key, never a stale hit. A hit prints the stored card
without importing numpy or pydantic: that, not the card's arithmetic (~10 ms), is what made
`caps` take ~0.5 s (`fleetsafe bench caps` measures both).

Entries are JSON files `<key>.json` holding the key and the card, written atomically (a
temporary file renamed into place). An entry that cannot be read, or whose key does not match
its name, is a miss. The directory is `$FLEETSAFE_CACHE_DIR`, else `$XDG_CACHE_HOME/fleetsafe`,
else `~/.cache/fleetsafe`, with `cards/` under it. Every failure to read or write the cache
costs only the cache: the card is then computed as if there were none.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from profiles import locate

FORMAT = "fleetsafe-card-cache/1"


def cache_dir() -> Path:
    root = os.environ.get("FLEETSAFE_CACHE_DIR")
    if root:
        return Path(root) / "cards"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "fleetsafe" / "cards"


def _code_digest() -> bytes:
    """The bytes of every module of the profiles package (the card's code), in name order."""
    h = hashlib.sha256()
    here = Path(__file__).parent
    for path in sorted(here.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.digest()


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("fleetsafe")
    except metadata.PackageNotFoundError:
        return "unknown"


def card_key(
    profile: str, policy: str, regions: str | None, options: Sequence[object]
) -> str | None:
    """The cache key of a card, or None when a file cannot be read (the card's own loading
    then reports it, with its usual error)."""
    h = hashlib.sha256(FORMAT.encode() + b"\0" + _version().encode() + b"\0")
    h.update(_code_digest())
    refs = (
        (profile, locate.KINDS["airframe"]),
        (policy, locate.KINDS["policy"]),
        (locate.BODY_REGIONS_ID if regions is None else regions, None),
    )
    try:
        for ref, folder in refs:
            data, source, _ = locate.read_ref(ref, folder)
            h.update(hashlib.sha256(data).digest() + source.encode() + b"\0")
    except locate.NotReadableError:
        return None
    h.update(json.dumps([repr(o) for o in options]).encode())
    return h.hexdigest()


def get(key: str, directory: Path | None = None) -> str | None:
    path = (directory or cache_dir()) / f"{key}.json"
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key or entry.get("format") != FORMAT:
        return None
    card = entry.get("card")
    return card if isinstance(card, str) else None


def put(key: str, card: str, directory: Path | None = None) -> None:
    d = directory or cache_dir()
    with contextlib.suppress(OSError):
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".card-", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"format": FORMAT, "key": key, "card": card}, f)
            os.replace(tmp, d / f"{key}.json")
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
