"""Load airframe profiles, the body-region table and facility policies from TOML.

A reference is either the id of a file shipped in `profiles/data/` (`"cognifly-carbon"`,
`"default"`) or a path to a TOML file (anything with a path separator or a `.toml` suffix):
`profiles.locate`.
Every failure is a `ProfileError` that names the file, the field as a dotted path
(`impact_models[1].restitution.coeffs`) and the allowed range or the reason. Each loaded file
also carries the sha256 of its bytes, which the compliance recorder logs.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

from pydantic import BaseModel, ValidationError

from profiles import locate
from profiles.locate import BODY_REGIONS_ID, KINDS
from profiles.models import (
    AirframeProfile,
    BodyRegionTable,
    FixedRegion,
    Policy,
    RegionSelection,
)

M = TypeVar("M", bound=BaseModel)


class ProfileError(ValueError):
    """A profile, policy or body-region file that cannot be used, and exactly why."""

    def __init__(self, file: str, field: str | None, reason: str, line: int | None = None) -> None:
        self.file = file
        self.field = field
        self.reason = reason
        self.line = line
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {field}: {reason}" if field else f"{where}: {reason}")


@dataclass(frozen=True)
class Loaded(Generic[M]):
    """A validated model, where it came from, and the sha256 of the file's bytes."""

    model: M
    source: str  # "package:profiles/data/..." for shipped files, else the path given
    sha256: str


# --------------------------------------------------------------------------- locating files


def list_airframes() -> list[str]:
    """Ids of the shipped airframe profiles."""
    return locate.shipped_ids(KINDS["airframe"])


def list_policies() -> list[str]:
    """Ids of the shipped policies."""
    return locate.shipped_ids(KINDS["policy"])


def _read(ref: str | Path, folder: str | None) -> tuple[bytes, str, str | None]:
    """(bytes, source label, shipped id or None)."""
    try:
        return locate.read_ref(ref, folder)
    except locate.NotReadableError as exc:
        raise ProfileError(exc.source, None, exc.reason) from exc


# --------------------------------------------------------------------------- parsing


_LINE = re.compile(r"at line (\d+)")


def _parse_toml(data: bytes, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ProfileError(source, None, f"not UTF-8 text (byte {exc.start})") from exc
    except tomllib.TOMLDecodeError as exc:
        m = _LINE.search(str(exc))
        line = int(m.group(1)) if m else None
        raise ProfileError(source, None, f"invalid TOML: {exc}", line=line) from exc


def _dotted(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


# A model-level validator's message starts with the field path relative to its model, e.g.
# "restitution.coeffs: E_r(3.2 m/s) = ..." (see profiles.models).
_REL_FIELD = re.compile(r"^([A-Za-z_][\w.\[\]]*): (.*)$", re.DOTALL)


def _describe(err: dict[str, Any]) -> tuple[str, str]:
    # Discriminated unions put the tag in the location ("region_selection.fixed.region"):
    # drop it, the user's file has no such level.
    loc = tuple(p for p in err["loc"] if p not in ("fixed", "altitude"))
    msg: str = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    m = _REL_FIELD.match(msg)
    if m:
        loc = (*loc, *m.group(1).split("."))
        msg = m.group(2)
    field = _dotted(loc) or "(top level)"
    if err["type"] == "extra_forbidden":
        msg = "unknown field (a typo? fields are listed in docs/profiles.md)"
    elif err["type"] == "missing":
        msg = "required field is missing"
    elif (
        "got " not in msg
        and not isinstance(err.get("input"), dict)
        and len(repr(err.get("input"))) <= 80
    ):
        msg = f"{msg} (got {err.get('input')!r})"
    return field, msg


def _validate(cls: type[M], doc: dict[str, Any], source: str) -> M:
    try:
        return cls.model_validate(doc)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        field, reason = _describe(dict(errors[0]))
        if len(errors) > 1:
            others = "; ".join("{}: {}".format(*_describe(dict(e))) for e in errors[1:4])
            reason += f" (and {len(errors) - 1} more: {others})"
        raise ProfileError(source, field, reason) from exc


def _load(cls: type[M], ref: str | Path, folder: str | None) -> Loaded[M]:
    data, source, shipped_id = _read(ref, folder)
    model = _validate(cls, _parse_toml(data, source), source)
    file_id = getattr(model, "id", None)
    if shipped_id is not None and file_id is not None and file_id != shipped_id:
        raise ProfileError(source, "id", f"must equal the file name {shipped_id!r}")
    return Loaded(model, source, hashlib.sha256(data).hexdigest())


# --------------------------------------------------------------------------- public API


def load_airframe_with_hash(ref: str | Path) -> Loaded[AirframeProfile]:
    return _load(AirframeProfile, ref, KINDS["airframe"])


def load_body_regions_with_hash(ref: str | Path | None = None) -> Loaded[BodyRegionTable]:
    return _load(BodyRegionTable, BODY_REGIONS_ID if ref is None else ref, None)


def _selection_regions(sel: RegionSelection | None, field: str) -> list[tuple[str, str]]:
    return [(f"{field}.region", sel.region)] if isinstance(sel, FixedRegion) else []


def check_policy_regions(loaded: Loaded[Policy], regions: BodyRegionTable) -> None:
    """Every region a policy names must exist in the body-region table."""
    policy = loaded.model
    named = _selection_regions(policy.region_selection, "region_selection")
    for i, zone in enumerate(policy.zones):
        if zone.overrides is not None:
            field = f"zones[{i}].overrides.region_selection"
            named += _selection_regions(zone.overrides.region_selection, field)
    known = [r.id for r in regions.regions]
    for field, region_id in named:
        if region_id not in known:
            raise ProfileError(
                loaded.source, field, f"unknown body region {region_id!r}; known: {known}"
            )


def load_policy_with_hash(
    ref: str | Path, regions: BodyRegionTable | None = None
) -> Loaded[Policy]:
    """Load a policy; its region names are checked against `regions` (default: shipped)."""
    loaded = _load(Policy, ref, KINDS["policy"])
    check_policy_regions(loaded, regions or load_body_regions())
    return loaded


def load_airframe(ref: str | Path) -> AirframeProfile:
    return load_airframe_with_hash(ref).model


def load_body_regions(ref: str | Path | None = None) -> BodyRegionTable:
    return load_body_regions_with_hash(ref).model


def load_policy(ref: str | Path, regions: BodyRegionTable | None = None) -> Policy:
    return load_policy_with_hash(ref, regions).model
