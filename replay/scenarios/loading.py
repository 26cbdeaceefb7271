"""Read a scenario file and resolve what it names: profiles, policy, regions, logs.

Errors are `ScenarioError`s in the project's one style, `file: field.path[index]: reason (got
value)`, naming the allowed range where pydantic gives one. Paths inside a scenario are
relative to the scenario file; a shipped id (no separator, no `.toml`) is looked up in the
package (`profiles/data`).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from profiles.loading import (
    Loaded,
    ProfileError,
    check_policy_regions,
    load_airframe_with_hash,
    load_body_regions_with_hash,
    load_policy_with_hash,
)
from profiles.models import AirframeProfile, BodyRegionTable, Policy
from replay.scenarios.model import FORMAT, Scenario
from supervisor.service.config import field_path

SUFFIX = ".scenario.toml"


class ScenarioError(ValueError):
    """A scenario file that cannot be used, and exactly why."""


def _format(origin: str, exc: ValidationError) -> str:
    lines = []
    for e in exc.errors(include_url=False):
        if e["type"] == "string_type" and isinstance(e.get("input"), dict):
            continue  # `policy = {...}`: the table branch's errors say what is wrong
        loc = field_path(tuple(p for p in e["loc"] if not _is_tag(p)))
        msg = str(e["msg"]).removeprefix("Value error, ")
        if e["type"] == "value_error" and ": " in msg:
            inner, _, rest = msg.partition(": ")
            if inner.replace("_", "").replace(".", "").replace("[", "").replace("]", "").isalnum():
                loc = f"{loc}.{inner}" if loc and not inner.startswith("[") else loc + inner
                msg = rest
        if e["type"] == "extra_forbidden":
            msg = "unknown field (a typo? every field is in docs/scenarios.md)"
        elif e["type"] == "union_tag_invalid":
            msg = f"{msg}"
        value = e.get("input")
        shown = not isinstance(value, dict | list | tuple) and e["type"] not in (
            "missing",
            "extra_forbidden",
        )
        got = f" (got {value!r:.60})" if "input" in e and shown else ""
        lines.append(f"{origin}: {loc or '(top level)'}: {msg}{got}")
    return "\n".join(lines[:5]) + (f"\n({len(lines) - 5} more)" if len(lines) > 5 else "")


def _is_tag(part: int | str) -> bool:
    """Discriminated unions put the tag in the location (`expect.0.zone_speed.max_mps`)."""
    from replay.scenarios.model import CHECK_KINDS

    return isinstance(part, str) and (
        part in CHECK_KINDS or part in ("str", "Policy") or part.startswith("function-")
    )


def parse_scenario(data: dict[str, Any], origin: str = "<scenario>") -> Scenario:
    fmt = data.get("format")
    if fmt != FORMAT:
        got = "missing" if fmt is None else f"{fmt!r}"
        raise ScenarioError(f"{origin}: format: must be {FORMAT!r} (got {got})")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format(origin, exc)) from None


def load_scenario(path: str | Path) -> Scenario:
    origin = str(path)
    try:
        text = Path(path).read_text("utf-8")
    except OSError as exc:
        raise ScenarioError(f"{origin}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{origin}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: not valid TOML: {exc}") from None
    return parse_scenario(data, origin)


# --------------------------------------------------------------------------- resolving


@dataclass(frozen=True)
class Resolved:
    """What a scenario names, loaded: the cap model's inputs with their file hashes."""

    scenario: Scenario
    origin: str  # the file (or "<api>")
    base: Path  # where relative paths start
    regions: Loaded[BodyRegionTable] | None  # None: the log's (or the shipped) table
    policy: Loaded[Policy] | Policy | None  # an inline policy has no file
    airframes: dict[str, Loaded[AirframeProfile]]  # by id: every airframe named

    def path(self, text: str) -> Path:
        p = Path(text)
        return p if p.is_absolute() else self.base / p


def _ref(base: Path, text: str) -> str | Path:
    is_path = "/" in text or "\\" in text or text.endswith(".toml")
    return (base / text if not Path(text).is_absolute() else Path(text)) if is_path else text


def resolve(scenario: Scenario, origin: str = "<api>", base: Path | None = None) -> Resolved:
    base = base if base is not None else Path.cwd()
    try:
        regions = (
            load_body_regions_with_hash(_ref(base, scenario.regions))
            if scenario.regions is not None
            else None
        )
        table = regions.model if regions is not None else load_body_regions_with_hash().model
        policy: Loaded[Policy] | Policy | None = None
        if isinstance(scenario.policy, str):
            policy = load_policy_with_hash(_ref(base, scenario.policy), table)
        elif isinstance(scenario.policy, Policy):
            policy = scenario.policy
            check_policy_regions(Loaded(policy, f"{origin}: policy", ""), table)
        airframes: dict[str, Loaded[AirframeProfile]] = {}
        for frame_id, ref in scenario.airframes.items():
            loaded = load_airframe_with_hash(_ref(base, ref))
            if loaded.model.id != frame_id:
                raise ScenarioError(
                    f"{origin}: airframes.{frame_id}: {ref} holds airframe "
                    f"{loaded.model.id!r}, not {frame_id!r}"
                )
            airframes[frame_id] = loaded
        for d in scenario.drones:
            if d.airframe not in airframes:
                loaded = load_airframe_with_hash(_ref(base, d.airframe))
                airframes[d.airframe] = loaded
    except ProfileError as exc:
        raise ScenarioError(f"{origin}: {exc}") from None
    return Resolved(scenario, origin, base, regions, policy, airframes)


def load_resolved(path: str | Path) -> Resolved:
    path = Path(path)
    return resolve(load_scenario(path), str(path), path.parent)
