"""The campaign manifest (TOML): airframe, sensors, units and the list of trials.

Validated with frozen pydantic models that refuse unknown fields; every error names the file,
the field (``trials[2].range_csv``) and the allowed range. CSV paths are relative to the
manifest's directory. See the package docstring for the full trial format.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from profiles.trials.errors import ManifestError
from profiles.trials.params import PipelineParams

FORMAT = "fleetsafe-trials/1"

Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]

# unit name -> factor to SI
FORCE_UNITS = {"N": 1.0, "kN": 1000.0}
DISTANCE_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
TIME_UNITS = {"s": 1.0, "ms": 0.001}
ACCEL_UNITS = {"m/s^2": 1.0, "g": 9.80665}


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AirframeSection(_Frozen):
    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_\-]*$", max_length=64)
    name: str = Field(min_length=1)
    mass_kg: Annotated[float, Field(gt=0.0, le=25.0, allow_inf_nan=False)]
    max_speed_mps: Annotated[float, Field(gt=0.0, le=40.0, allow_inf_nan=False)]
    max_decel_mps2: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)]
    radius_m: Annotated[float, Field(ge=0.0, le=2.0)] = 0.0
    notes: str = ""


class SensorsSection(_Frozen):
    force_rate_hz: Pos = 6250.0
    range_rate_hz: Pos = 1000.0
    time_column: str = "time_s"
    force_columns: tuple[str, ...] = Field(
        default=("force_1_n", "force_2_n", "force_3_n"), min_length=1
    )
    accel_column: str | None = None
    distance_column: str = "distance_m"
    trigger_column: str = "trigger_v"
    load_cell_full_scale_n: Pos | None = Field(
        default=None, description="per-channel full scale; samples at it are clipped"
    )


class UnitsSection(_Frozen):
    time: Literal["s", "ms"] = "s"
    force: Literal["N", "kN"] = "N"
    distance: Literal["m", "cm", "mm"] = "m"
    acceleration: Literal["m/s^2", "g"] = "m/s^2"


class TrialEntry(_Frozen):
    id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$", max_length=80)
    tilt_deg: Annotated[float, Field(ge=0.0, le=90.0)] | None = None
    force_csv: str = Field(min_length=1)
    range_csv: str = Field(min_length=1)
    trigger_force_s: float | None = Field(
        default=None, description="trigger time on the force clock"
    )
    trigger_range_s: float | None = Field(
        default=None, description="trigger time on the range clock"
    )
    notes: str = ""


class Manifest(_Frozen):
    format: Literal["fleetsafe-trials/1", "fleetsafe-bench/1"] = "fleetsafe-trials/1"
    date: str = Field(min_length=4, description="ISO date of the campaign")
    tilt_deg: Annotated[float, Field(ge=0.0, le=90.0)] = Field(
        default=0.0, description="orientation of every trial that does not set its own"
    )
    airframe: AirframeSection
    sensors: SensorsSection = SensorsSection()
    units: UnitsSection = UnitsSection()
    pipeline: PipelineParams = PipelineParams()
    trials: tuple[TrialEntry, ...] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique_ids(self) -> Manifest:
        ids = [t.id for t in self.trials]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"trials: ids must be unique, repeated: {dup}")
        return self

    def trial_tilt_deg(self, entry: TrialEntry) -> float:
        return self.tilt_deg if entry.tilt_deg is None else entry.tilt_deg


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def format_validation_error(path: Path | str, err: ValidationError) -> str:
    lines = [f"{path}: invalid manifest ({err.error_count()} problem(s))"]
    for e in err.errors():
        got = "" if e["type"] == "missing" else f" (got {e.get('input')!r})"
        lines.append(f"  {path}: {_loc(tuple(e['loc']))}: {e['msg']}{got}")
    return lines[1].strip() if len(lines) == 2 else "\n".join(lines)  # one problem: one line


def parse_manifest(data: dict[str, object], path: Path | str = "<manifest>") -> Manifest:
    try:
        return Manifest.model_validate(data)
    except ValidationError as err:
        raise ManifestError(format_validation_error(path, err)) from None


def load_manifest(path: Path | str) -> Manifest:
    """Read and validate a manifest; checks that every CSV it names exists."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ManifestError(f"{path}: manifest not found") from None
    except tomllib.TOMLDecodeError as err:
        raise ManifestError(f"{path}: not valid TOML: {err}") from None
    manifest = parse_manifest(data, path)
    missing = []
    for i, t in enumerate(manifest.trials):
        for field in ("force_csv", "range_csv"):
            f = path.parent / getattr(t, field)
            if not f.is_file():
                missing.append(f"  {path}: trials[{i}].{field}: file not found: {f}")
    if missing:
        raise ManifestError("\n".join([f"{path}: missing trial files", *missing]))
    return manifest
