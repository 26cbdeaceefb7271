"""`fleetsafe caps --json` (issue 14): real output validated against the published schema,
docs/caps.schema.json, and its numbers against the physics at full precision."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from profiles.card_json import CapsCard, json_schema
from profiles.loading import (
    load_airframe_with_hash,
    load_body_regions,
    load_body_regions_with_hash,
    load_policy_with_hash,
)
from profiles.physics import force_cap_table

SCHEMA_PATH = Path(__file__).resolve().parents[2] / "docs" / "caps.schema.json"
TYPES: dict[str, Any] = {
    "object": dict,
    "array": list,
    "string": str,
    "boolean": bool,
    "null": type(None),
}


def validate(value: Any, schema: dict[str, Any], root: dict[str, Any], path: str = "$") -> None:
    """The JSON Schema keywords the published schema uses, checked strictly."""
    if "$ref" in schema:
        name = schema["$ref"].removeprefix("#/$defs/")
        validate(value, root["$defs"][name], root, path)
    if "anyOf" in schema:
        errors = []
        for option in schema["anyOf"]:
            try:
                validate(value, option, root, path)
                break
            except AssertionError as exc:
                errors.append(str(exc))
        else:
            raise AssertionError(f"{path}: matches no anyOf option: {errors}")
    if "const" in schema:
        assert value == schema["const"], f"{path}: {value!r} != const {schema['const']!r}"
    if "enum" in schema:
        assert value in schema["enum"], f"{path}: {value!r} not in {schema['enum']}"
    kind = schema.get("type")
    if kind == "number":
        assert isinstance(value, int | float) and not isinstance(value, bool), f"{path}: number"
    elif kind == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), f"{path}: integer"
    elif kind is not None:
        assert isinstance(value, TYPES[kind]), f"{path}: expected {kind}, got {value!r}"
    if "pattern" in schema:
        assert re.search(schema["pattern"], value), f"{path}: {value!r} !~ {schema['pattern']}"
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key in schema.get("required", []):
            assert key in value, f"{path}: missing required {key!r}"
        for key, item in value.items():
            if key in props:
                validate(item, props[key], root, f"{path}.{key}")
            elif schema.get("additionalProperties") is False:
                raise AssertionError(f"{path}: unexpected member {key!r}")
    if isinstance(value, list):
        assert len(value) >= schema.get("minItems", 0), f"{path}: too few items"
        assert len(value) <= schema.get("maxItems", len(value)), f"{path}: too many items"
        prefix = schema.get("prefixItems", [])
        for i, item in enumerate(value):
            sub = prefix[i] if i < len(prefix) else schema.get("items", {})
            validate(item, sub, root, f"{path}[{i}]")


def _caps_json(*args: str) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "caps", "--json", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_the_published_schema_is_the_models() -> None:
    assert SCHEMA_PATH.read_text(encoding="utf-8") == json_schema(), (
        "docs/caps.schema.json is stale: python -m profiles.card_json --schema > "
        "docs/caps.schema.json"
    )


@pytest.mark.parametrize(
    ("profile", "policy"),
    [("cognifly-carbon", "default"), ("dji-avata", "warehouse-altitude")],
)
def test_caps_json_validates_and_carries_full_precision(profile: str, policy: str) -> None:
    doc = _caps_json("--profile", profile, "--policy", policy)
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    validate(doc, schema, schema)
    card = CapsCard.model_validate(doc)  # and the models that wrote it accept it back
    assert card.format == "fleetsafe-caps/1"
    af = load_airframe_with_hash(profile)
    pol = load_policy_with_hash(policy)
    assert (card.airframe.sha256, card.policy.sha256) == (af.sha256, pol.sha256)
    assert card.regions.sha256 == load_body_regions_with_hash().sha256
    table = force_cap_table(af.model, load_body_regions(), pol.model)
    for k, model in enumerate(card.impact_models):
        assert (
            model.restitution_valid_speed_mps
            == af.model.impact_models[k].restitution.valid_speed_mps
        )
        for r, row in enumerate(model.regions):
            cap = table.caps[k][r]
            assert row.region_id == table.region_ids[r]
            assert row.cap_mps == float(table.speed_mps[k, r])  # exact: the shortest repr
            assert row.binding == cap.model_kind.value
            chosen = row.bench if row.binding == "bench" else row.iso
            assert chosen.speed_mps == row.cap_mps and chosen.extrapolated == cap.extrapolated
    assert len(card.zones) == len(pol.model.zones)


def test_schema_validator_rejects_what_it_should() -> None:
    """The checker above can fail: a wrong type, a stray member, a missing field."""
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    doc = _caps_json()
    bad_type = json.loads(json.dumps(doc))
    bad_type["impact_models"][0]["regions"][0]["cap_mps"] = "fast"
    extra = json.loads(json.dumps(doc))
    extra["airframe"]["colour"] = "red"
    missing = json.loads(json.dumps(doc))
    del missing["separation"]["rows"]
    for bad in (bad_type, extra, missing):
        with pytest.raises(AssertionError):
            validate(bad, schema, schema)
