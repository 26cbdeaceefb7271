"""Decisions: every drone's caps, the binding one, and why — as arrays, and per drone.

`DecisionBatch` holds one row per drone (cheap to compute, publish and log); `Decision` is one
row spelled out with names, for the wire, logs and reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from supervisor.core.reasons import (
    B_CLOSING,
    B_COMMAND_STALE,
    B_FORCE,
    B_PLATFORM,
    B_POSE_STALE,
    B_SEPARATION,
    B_STOP,
    B_STOP_LAND,
    B_ZONE,
    Binding,
    flag_labels,
)

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
# Limited commands are scaled to cap × SAFETY_SHRINK, so that |limited| <= cap despite rounding
# (both core paths use this one constant: they must agree to the bit).
SAFETY_SHRINK = 1.0 - 1e-12
# code -> member, without `Binding(code)` (an enum call costs ~1.5 µs per reason)
_BINDING_OF = {int(b): b for b in Binding}


@dataclass(frozen=True)
class Decision:
    drone_id: str
    now_ns: int
    cap_mps: float
    binding: str
    reason: str
    platform_cap_mps: float
    zone_cap_mps: float
    force_cap_mps: float
    separation_cap_mps: float
    limited_velocity_mps: tuple[float, float, float]
    limited_yaw_rate_rps: float
    command_velocity_mps: tuple[float, float, float]
    command_stamp_ns: int
    pose_stamp_ns: int
    nearest_person_id: str | None
    nearest_source_id: str | None
    nearest_distance_m: float  # after uncertainty, airframe radius and age; inf if none
    body_region: str
    impact_tilt_deg: float
    tilt_deg: float
    zone_id: str | None
    stale_source_id: str | None
    flags: tuple[str, ...]
    stop: str | None = None  # the operator stop that binds, when binding is stop/stop_land
    # The closing-speed model (policy separation = "closing"): the person whose closing
    # component bound the command, and the closing-speed cap towards them (None: none bound).
    separation_model: str = "speed"
    closing_person_id: str | None = None
    closing_source_id: str | None = None
    closing_cap_mps: float | None = None

    def caps_mps(self) -> dict[str, float]:
        return {
            "platform": self.platform_cap_mps,
            "zone": self.zone_cap_mps,
            "force": self.force_cap_mps,
            "separation": self.separation_cap_mps,
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "drone_id": self.drone_id,
            "stamp_ns": self.now_ns,
            "cap_mps": self.cap_mps,
            "binding": self.binding,
            "reason": self.reason,
            "caps_mps": self.caps_mps(),
            "nearest_person": None
            if self.nearest_person_id is None
            else {
                "source": self.nearest_source_id,
                "id": self.nearest_person_id,
                "distance_m": self.nearest_distance_m,
            },
            "body_region": self.body_region,
            "impact_tilt_deg": self.impact_tilt_deg,
            "tilt_deg": self.tilt_deg,
            "zone": self.zone_id,
            "stale_source": self.stale_source_id,
            "flags": list(self.flags),
            "stop": self.stop,
            "separation_model": self.separation_model,
            "closing": None
            if self.closing_person_id is None
            else {
                "source": self.closing_source_id,
                "id": self.closing_person_id,
                "cap_mps": self.closing_cap_mps,
            },
        }


@dataclass(frozen=True)
class DecisionBatch:
    """One row per drone of the fleet state it was computed from."""

    now_ns: int
    drone_ids: tuple[str, ...]
    cap_mps: F64
    binding: I64  # Binding codes
    flags: I64  # Flag bits
    platform_cap_mps: F64
    zone_cap_mps: F64
    force_cap_mps: F64
    separation_cap_mps: F64
    limited_velocity_mps: F64  # (N, 3)
    limited_yaw_rate_rps: F64
    command_velocity_mps: F64  # (N, 3) as received
    command_stamp_ns: I64
    pose_stamp_ns: I64
    nearest_person: I64  # index into the snapshot's persons, -1 for none
    nearest_distance_m: F64
    region_index: I64
    model_index: I64  # impact model (by tilt order) that bound the force cap
    impact_tilt_deg: F64
    tilt_deg: F64
    zone_index: I64  # the zone whose limit or override applied, -1 for none
    stale_source: I64  # a stale source covering the drone, -1 for none
    # name tables for spelling rows out
    person_ids: tuple[str, ...]
    person_sources: tuple[str, ...]
    source_ids: tuple[str, ...]
    region_ids: tuple[str, ...]
    zone_ids: tuple[str, ...]
    invalid_reason: tuple[str | None, ...]
    # rows bound by an operator stop (binding STOP or STOP_LAND, core/stopped.py): the index of
    # that stop in `stop_labels`; None when no stop binds any row
    stop_index: I64 | None = None
    stop_labels: tuple[str, ...] = ()
    # The separation model each row was decided under: one for all rows, or per row where a
    # zone's overrides choose another. The closing-speed model only (None under "speed"): per
    # row, the person whose closing component bound the command (index into person_ids, -1
    # for none) and the closing-speed cap towards them (m/s, inf for none).
    separation_model: str | tuple[str, ...] = "speed"
    closing_person: I64 | None = None
    closing_cap_mps: F64 | None = None

    def __len__(self) -> int:
        return len(self.drone_ids)

    def lists(self) -> RowLists:
        """The columns a limited command and its reason read, as Python lists: for a caller
        that spells out rows of one batch one by one (the service's outputs)."""
        return RowLists(self)

    def reason(self, i: int, lists: RowLists | None = None) -> str:
        """Why row `i` came out as it did. With `lists` (this batch's `lists()`), the row's
        values are read from them: the same text, from Python values rather than numpy scalars
        (each scalar read costs ~0.1 µs). In the fleet of `fleetsafe bench loop` (500 drones,
        100 commands per iteration, mostly separation-bound) this method took ~3.5 µs per
        served command; ~2.6 µs now from the arrays, ~1.6 µs from `lists`."""
        c: Any = self if lists is None else lists
        code = c.binding[i]
        b = _BINDING_OF[code]  # an unknown code fails here
        # compared as plain ints: comparing enum members costs ~0.1 µs each, `in` a pair ~0.4
        cap = c.cap_mps[i]
        if code == B_PLATFORM:
            return f"platform max speed {cap:.2f} m/s"
        if code == B_ZONE:
            z = self.zone_ids[c.zone_index[i]]
            return f"zone {z} limit {cap:.2f} m/s" + (" (no-fly)" if cap == 0.0 else "")
        if code in (B_STOP, B_STOP_LAND):
            what = "land" if code == B_STOP_LAND else "hold"
            return f"stop {self.stop_of(i, lists)}: {what}"
        region = self.region_ids[c.region_index[i]]
        if code == B_CLOSING:
            return self._closing_reason(i, lists)
        if code in (B_FORCE, B_SEPARATION):
            who = self._who(i, c)
            kind = "contact-force cap" if code == B_FORCE else "separation cap"
            return f"{kind} {cap:.2f} m/s for {region} at tilt model {c.impact_tilt_deg[i]:g}°{who}"
        detail = self.invalid_reason[i]
        if code == B_POSE_STALE:
            return "pose stale: hover"
        if code == B_COMMAND_STALE:
            return "command stale: zero sent"
        return f"{b.label}: {detail or 'non-finite input'}: hover"

    def separation_of(self, i: int) -> str:
        m = self.separation_model
        return m if isinstance(m, str) else m[i]

    def closing_of(self, i: int, lists: RowLists | None = None) -> tuple[int, float]:
        """(person index, closing cap) of the person whose closing component bound row i, or
        (-1, inf). `lists`: as in `reason`."""
        if self.closing_person is None or self.closing_cap_mps is None:
            return -1, float("inf")
        if lists is not None:
            return lists.closing_person[i], lists.closing_cap_mps[i]
        return int(self.closing_person[i]), float(self.closing_cap_mps[i])

    def _closing_reason(self, i: int, lists: RowLists | None) -> str:
        p, c = self.closing_of(i, lists)
        who = f"{self.person_sources[p]}/{self.person_ids[p]}" if p >= 0 else "a person"
        cap = self.cap_mps[i] if lists is None else lists.cap_mps[i]
        return (
            f"closing-speed cap {c:.2f} m/s towards person {who}: the command's component "
            f"towards them limited, the rest kept (speed cap {float(cap):.2f} m/s)"
        )

    def _who(self, i: int, c: Any) -> str:
        s = c.stale_source[i]
        p = c.nearest_person[i]
        distance_m = c.nearest_distance_m[i]
        if s >= 0 and (p < 0 or distance_m <= 0.0):
            return f", source {self.source_ids[s]} stale: person assumed anywhere it covers"
        if p >= 0:
            return f", person {self.person_sources[p]}/{self.person_ids[p]} at {distance_m:.2f} m"
        if distance_m == 0.0:
            return ", no detection source: person assumed anywhere"
        return ""

    def row(self, i: int) -> Decision:
        p = int(self.nearest_person[i])
        z = int(self.zone_index[i])
        s = int(self.stale_source[i])
        cp, cc = self.closing_of(i)
        return Decision(
            drone_id=self.drone_ids[i],
            now_ns=self.now_ns,
            cap_mps=float(self.cap_mps[i]),
            binding=Binding(int(self.binding[i])).label,
            reason=self.reason(i),
            platform_cap_mps=float(self.platform_cap_mps[i]),
            zone_cap_mps=float(self.zone_cap_mps[i]),
            force_cap_mps=float(self.force_cap_mps[i]),
            separation_cap_mps=float(self.separation_cap_mps[i]),
            limited_velocity_mps=_vec(self.limited_velocity_mps[i]),
            limited_yaw_rate_rps=float(self.limited_yaw_rate_rps[i]),
            command_velocity_mps=_vec(self.command_velocity_mps[i]),
            command_stamp_ns=int(self.command_stamp_ns[i]),
            pose_stamp_ns=int(self.pose_stamp_ns[i]),
            nearest_person_id=self.person_ids[p] if p >= 0 else None,
            nearest_source_id=self.person_sources[p] if p >= 0 else None,
            nearest_distance_m=float(self.nearest_distance_m[i]),
            body_region=self.region_ids[int(self.region_index[i])],
            impact_tilt_deg=float(self.impact_tilt_deg[i]),
            tilt_deg=float(self.tilt_deg[i]),
            zone_id=self.zone_ids[z] if z >= 0 else None,
            stale_source_id=self.source_ids[s] if s >= 0 else None,
            flags=flag_labels(int(self.flags[i])),
            stop=self.stop_of(i),
            separation_model=self.separation_of(i),
            closing_person_id=self.person_ids[cp] if cp >= 0 else None,
            closing_source_id=self.person_sources[cp] if cp >= 0 else None,
            closing_cap_mps=cc if cp >= 0 else None,
        )

    def stop_of(self, i: int, lists: RowLists | None = None) -> str | None:
        """The stop binding row `i` (its label), or None. `lists`: as in `reason`."""
        if self.stop_index is None:
            return None
        k = int(self.stop_index[i]) if lists is None else lists.stop_index[i]
        return None if k < 0 else self.stop_labels[k]

    def rows(self) -> list[Decision]:
        return [self.row(i) for i in range(len(self))]


class RowLists:
    """The columns of a `DecisionBatch` that every limited command and its reason read, as
    Python lists (`batch.lists()`): `tolist` costs ~0.1 µs per column for a few rows, reading a
    list item a fraction of reading a numpy scalar and converting it (measured on `fleetsafe
    bench loop`, see `DecisionBatch.reason`). The batch must not change while they are in use
    (nothing changes a batch once made)."""

    __slots__ = (
        "binding",
        "cap_mps",
        "closing_cap_mps",
        "closing_person",
        "command_stamp_ns",
        "impact_tilt_deg",
        "limited_velocity_mps",
        "limited_yaw_rate_rps",
        "nearest_distance_m",
        "nearest_person",
        "region_index",
        "stale_source",
        "stop_index",
        "zone_index",
    )

    def __init__(self, batch: DecisionBatch) -> None:
        self.binding: list[int] = batch.binding.tolist()
        self.cap_mps: list[float] = batch.cap_mps.tolist()
        self.limited_velocity_mps: list[list[float]] = batch.limited_velocity_mps.tolist()
        self.limited_yaw_rate_rps: list[float] = batch.limited_yaw_rate_rps.tolist()
        self.command_stamp_ns: list[int] = batch.command_stamp_ns.tolist()
        self.nearest_person: list[int] = batch.nearest_person.tolist()
        self.nearest_distance_m: list[float] = batch.nearest_distance_m.tolist()
        self.region_index: list[int] = batch.region_index.tolist()
        self.impact_tilt_deg: list[float] = batch.impact_tilt_deg.tolist()
        self.zone_index: list[int] = batch.zone_index.tolist()
        self.stale_source: list[int] = batch.stale_source.tolist()
        si, cp, cc = batch.stop_index, batch.closing_person, batch.closing_cap_mps
        self.stop_index: list[int] = [] if si is None else si.tolist()  # read only if set
        self.closing_person: list[int] = [] if cp is None else cp.tolist()
        self.closing_cap_mps: list[float] = [] if cc is None else cc.tolist()


def _vec(v: F64) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
