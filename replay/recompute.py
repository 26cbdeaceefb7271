"""One pass over a log: rebuild the core, replay the inputs, re-decide every logged batch.

`LogReplay.run(visitor)` reads each file in turn (truncation tolerant), decodes with the
log's own schemas, applies inputs to the state exactly as the service did (same values, same
`recv_ns`, same order) and, at the first logged row of each decision batch, calls `decide` at
the logged decision time. The visitor sees every raw message (for the hash chain), every
input, and every logged decision next to its recomputed batch.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replay.decode import InputValue, SchemaDecoder, to_input
from replay.logsession import Core, build_core
from replay.reader import LogMessage, LogReader, ReadReport
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Pose, Rejected, VelocityCommand

# Decision fields compared between the log and the recomputation (exact; NaN equals NaN).
FIELDS = (
    "drone_id",
    "cap_mps",
    "binding_code",
    "flags",
    "platform_cap_mps",
    "zone_cap_mps",
    "force_cap_mps",
    "separation_cap_mps",
    "limited_velocity_mps.x",
    "limited_velocity_mps.y",
    "limited_velocity_mps.z",
    "limited_yaw_rate_rps",
    "command_velocity_mps.x",
    "command_velocity_mps.y",
    "command_velocity_mps.z",
    "command_stamp_ns",
    "pose_stamp_ns",
    "nearest_distance_m",
    "impact_tilt_deg",
    "tilt_deg",
    "model_index",
    "nearest_person_id",
    "nearest_source_id",
    "body_region",
    "zone_id",
    "stale_source_id",
)
LOGGED_FIELDS = operator.attrgetter(*FIELDS)  # a logged Decision's FIELDS as a tuple


class Recomputed:
    """A re-decided batch, with its rows spelled as tuples in `FIELDS` order (built once per
    batch from the arrays, so comparing a logged row is one tuple comparison)."""

    def __init__(self, batch: DecisionBatch) -> None:
        self.batch = batch
        self.n = len(batch.drone_ids)
        self._rows: list[tuple[Any, ...]] | None = None

    def __len__(self) -> int:
        return self.n

    def cap_mps(self, i: int) -> float:
        return float(self.rows()[i][1])

    def rows(self) -> list[tuple[Any, ...]]:
        if self._rows is None:
            b = self.batch
            pid = [b.person_ids[p] if p >= 0 else "" for p in b.nearest_person.tolist()]
            psrc = [b.person_sources[p] if p >= 0 else "" for p in b.nearest_person.tolist()]
            lim = b.limited_velocity_mps.T.tolist()
            cmd = b.command_velocity_mps.T.tolist()
            self._rows = list(
                zip(
                    b.drone_ids,
                    b.cap_mps.tolist(),
                    b.binding.tolist(),
                    b.flags.tolist(),
                    b.platform_cap_mps.tolist(),
                    b.zone_cap_mps.tolist(),
                    b.force_cap_mps.tolist(),
                    b.separation_cap_mps.tolist(),
                    *lim,
                    b.limited_yaw_rate_rps.tolist(),
                    *cmd,
                    b.command_stamp_ns.tolist(),
                    b.pose_stamp_ns.tolist(),
                    b.nearest_distance_m.tolist(),
                    b.impact_tilt_deg.tolist(),
                    b.tilt_deg.tolist(),
                    b.model_index.tolist(),
                    pid,
                    psrc,
                    [b.region_ids[r] for r in b.region_index.tolist()],
                    [b.zone_ids[z] if z >= 0 else "" for z in b.zone_index.tolist()],
                    [b.source_ids[x] if x >= 0 else "" for x in b.stale_source.tolist()],
                    strict=True,
                )
            )
        return self._rows


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b)


def decision_diff(
    logged: Any, rec: Recomputed, i: int, with_reason: bool = False
) -> dict[str, tuple[Any, Any]]:
    """Fields where the logged decision differs from recomputed row i: name -> (log, new).
    `with_reason` also compares the reason text (replay; the audit compares its inputs)."""
    if i >= rec.n:
        return {"row": (i, rec.n)}
    old, new = LOGGED_FIELDS(logged), rec.rows()[i]
    out: dict[str, tuple[Any, Any]] = {}
    if old != new:  # NaN != NaN: look field by field
        out = {n: (a, b) for n, a, b in zip(FIELDS, old, new, strict=True) if not _same(a, b)}
    if with_reason:
        reason = rec.batch.reason(i)
        if logged.reason != reason:
            out["reason"] = (logged.reason, reason)
    return out


class Visitor:
    """What a pass over a log tells its observer; every hook defaults to doing nothing, so a
    visitor overrides only the ones it needs."""

    def on_file(self, path: Path, reader: LogReader) -> None:
        return None

    def on_message(self, msg: LogMessage, decoded: Any) -> None:
        return None

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        return None

    def on_input(self, kind: str, recv_ns: int, value: InputValue, core: Core) -> None:
        return None

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        return None

    def on_checkpoint(self, checkpoint: Any) -> None:
        return None

    def on_file_end(self, path: Path, report: ReadReport) -> None:
        return None


def apply_input(core: Core, kind: str, recv_ns: int, value: InputValue) -> None:
    """Exactly what the service does with each input (see supervisor.service.sink)."""
    if kind == "pose" and isinstance(value, Pose):
        if value.drone_id in core.fleet.index:
            core.fleet.apply_pose(value, recv_ns)
    elif kind == "cmd_vel" and isinstance(value, VelocityCommand):
        if value.drone_id in core.fleet.index:
            core.fleet.apply_command(value, recv_ns)
    elif isinstance(value, Detections):
        core.detections.apply(value, recv_ns)
    elif isinstance(value, Rejected):
        _reject(core, value)


def _reject(core: Core, r: Rejected) -> None:
    """The service's rule (supervisor/service/ingest.py): a payload refused for its content
    marks the input invalid until the next valid one; a refused key (unknown drone, wrong
    codec, bad source id) changes no state. Reasons read "<kind>: <field>: <problem>"."""
    kind, _, detail = r.reason.partition(": ")
    if kind not in ("pose", "cmd_vel", "detections"):  # no kind prefix: infer it from the key
        kind = (
            "pose"
            if r.key.endswith("/pose")
            else "detections"
            if "/detections/" in r.key
            else "cmd_vel"
        )
        detail = r.reason
    if detail.startswith("key: "):
        return
    if kind == "detections":
        if r.source_id is not None:
            core.detections.reject(r.source_id)
    elif r.drone_id is not None and r.drone_id in core.fleet.index:
        if kind == "pose":
            core.fleet.reject_pose(r.drone_id, detail)
        else:
            core.fleet.reject_command(r.drone_id, detail)


@dataclass
class LogReplay:
    paths: Sequence[Path]
    decoder: SchemaDecoder = field(default_factory=SchemaDecoder)
    redecide: bool = True  # False: rebuild state only (viewers), no decide per batch
    reports: list[ReadReport] = field(default_factory=list)

    def run(self, visitor: Visitor) -> None:
        core: Core | None = None
        session_id = None
        shorts: dict[str, str] = {}
        for path in self.paths:
            with open(path, "rb") as f:
                reader = LogReader(f)
                visitor.on_file(Path(path), reader)
                batch_seq = -1
                rec: Recomputed | None = None
                parse: dict[str, Any] = {}  # schema name -> its class's FromString, this file
                for msg in reader.messages():
                    short = shorts.get(msg.schema)
                    if short is None:
                        short = shorts[msg.schema] = msg.schema.rsplit(".", 1)[-1]
                    from_string = parse.get(msg.schema)
                    if from_string is None:
                        cls = self.decoder.message_class(msg.schema, reader.schema_data)
                        from_string = parse[msg.schema] = cls.FromString
                    m = from_string(msg.data)
                    visitor.on_message(msg, m)
                    if short == "Decision":
                        if self.redecide and core is not None and m.batch_seq != batch_seq:
                            batch_seq = m.batch_seq
                            det = core.detections.snapshot(m.stamp_ns)
                            subset = list(m.subset_rows) or None  # a batch for part of the fleet
                            batch = decide(
                                core.model, core.fleet, det, m.stamp_ns, core.timeouts, subset
                            )
                            rec = Recomputed(batch)
                        visitor.on_decision(m, rec if core is not None else None, core)
                    elif short == "Checkpoint":
                        visitor.on_checkpoint(m)
                    elif short == "Session":
                        if m.session_id != session_id or core is None:
                            # a new session (not a rotation of the one in progress): new state
                            session_id, core = m.session_id, None
                        error = None
                        if core is None:
                            core, error = self._core(m, reader)
                        visitor.on_session(m, core, error)
                    elif core is not None:
                        inp = to_input(short, m)
                        if inp is not None:
                            apply_input(core, *inp)
                            visitor.on_input(*inp, core)
                self.reports.append(reader.report)
                visitor.on_file_end(Path(path), reader.report)

    def _core(self, session: Any, reader: LogReader) -> tuple[Core | None, str | None]:
        from replay.logsession import SessionError

        try:
            # attachments precede the first chunk; read lazily in case a writer reorders them
            return build_core(session, reader.attachments), None
        except (SessionError, ValueError) as exc:
            return None, str(exc)
