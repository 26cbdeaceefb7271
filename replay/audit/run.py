"""The audit: one pass over the logs through every check (the verdict's rules:
replay/audit/verdict.py)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replay.audit.chain_check import ChainVerifier, VerifyKeys
from replay.audit.compliance import OUTPUT_TOLERANCE_MPS, CommandCompliance, StateCompliance
from replay.audit.episodes import StaleEpisodes
from replay.audit.exposure import Exposure
from replay.audit.gaps import Feed, Gaps
from replay.audit.pairing import MAX_BACKLOG_ROWS, TailPairing
from replay.audit.refusals import Refusals
from replay.audit.series import Series
from replay.audit.stops import StopCompliance
from replay.audit.tail_proc import TailJob
from replay.audit.verdict import verdict as decide_verdict
from replay.compare import LOGGED_FIELDS, Recomputed, row_check
from replay.decode import InputValue, SchemaDecoder
from replay.evidence import refuse_unread, screen
from replay.logsession import Core, build_core
from replay.reader import LogMessage, LogReader, ReadReport
from replay.recompute import STACK_BATCHES, LogReplay, Visitor
from replay.split import Split, head_fraction
from supervisor.core.inputs import Detections, Pose, Rejected
from supervisor.stops.record import StopRecord


@dataclass(frozen=True)
class AuditOptions:
    key: bytes | None = None  # HMAC key (`--key-file`)
    response_time_s: float | None = None  # default: policy latency + v_max / a_max
    state_tolerance_mps: float = 0.05
    # a second (forked) process verifies the hash chain and re-decides the log's tail
    chain_process: bool = False
    # called after each chunk with (bytes read, bytes in all the files): for long audits
    progress: Callable[[int, int], None] | None = None
    # raw Ed25519 public keys whose checkpoint signatures are trusted (`--trust`)
    trusted: tuple[bytes, ...] = ()

    @property
    def keys(self) -> VerifyKeys:
        return VerifyKeys(self.key, self.trusted)


@dataclass
class AuditResult:
    verdict: str
    reasons: list[str]
    report: dict[str, Any]
    series: Series
    core: Core | None
    processes: int = 1  # 2 when a second process verified the chain and re-decided the tail


def _no_feed(ident: str, t_ns: int) -> None:
    return None


@dataclass
class _Auditor(Visitor):
    options: AuditOptions
    chain: ChainVerifier | None  # None: a TailJob verifies the chain in a second process
    command: CommandCompliance = field(default_factory=CommandCompliance)
    episodes: StaleEpisodes = field(default_factory=StaleEpisodes)
    series: Series = field(default_factory=Series)
    refusals: Refusals = field(default_factory=Refusals)
    state: StateCompliance | None = None
    stops: StopCompliance | None = None
    exposure: Exposure | None = None
    gaps: Gaps | None = None
    core: Core | None = None
    errors: list[str] = field(default_factory=list)
    undecodable: int = 0  # records that do not parse with the log's own schemas
    undecodable_examples: list[dict[str, Any]] = field(default_factory=list)
    files: list[dict[str, Any]] = field(default_factory=list)
    session: Any = None
    # the second process (None: this one re-decides everything), and its checks of the
    # tail's rows paired with the rows read here
    tail: TailJob | None = None
    pairing: TailPairing | None = None
    # rows whose re-decision is stacked with later ones (LogReplay(stack=)): compared on flush
    awaiting: list[tuple[Any, tuple[Any, ...], float, Recomputed, bool]] = field(
        default_factory=list
    )
    total_bytes: int = 0  # the files' sizes, for `options.progress`
    _read_bytes: int = 0  # the sizes of the files read so far
    _reader: LogReader | None = None
    # the gap checks of the per-tick streams (set with `gaps`)
    _pose_gaps: Feed = field(default=_no_feed)
    _command_gaps: Feed = field(default=_no_feed)
    _decision_gaps: Feed = field(default=_no_feed)

    def on_file(self, path: Path, reader: LogReader) -> None:
        if self.chain is not None:
            self.chain.start_file(path.name)
        self._reader = reader

    def on_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        progress = self.options.progress
        if progress is not None and self._reader is not None:
            progress(self._read_bytes + self._reader.chunk_offset_bytes, self.total_bytes)

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        if error:
            self.errors.append(error)
        self.session = session
        self.command.marks_drops &= bool(getattr(session, "marks_drops", False))
        if core is None or core is self.core:
            return
        self.core = core
        m, t = core.model, core.timeouts
        resp: dict[str, int] = {}
        af_of: dict[str, int] = {}
        for i, d in enumerate(core.fleet.ids):
            af = int(core.fleet.airframe_index[i])
            af_of[d] = af
            r_s = self.options.response_time_s
            if r_s is None:
                r_s = m.policy.response_latency_s + m.max_speed_mps[af] / m.max_decel_mps2[af]
            resp[d] = round(r_s * 1e9)
        self.state = StateCompliance(resp, self.options.state_tolerance_mps)
        self.stops = StopCompliance(resp, self.options.state_tolerance_mps, core.land_speed_mps)
        self.exposure = Exposure(
            m, af_of, self.options.state_tolerance_mps, latest_pose=self.series.latest_pose
        )
        self.gaps = Gaps(
            {
                "pose": t.pose_ns,
                "cmd_vel": t.command_ns,
                "detections": t.detection_ns,
                "decision": _decision_gap_ns(session, t.pose_ns),
            }
        )
        self._pose_gaps = self.gaps.stream("pose")
        self._command_gaps = self.gaps.stream("cmd_vel")
        self._decision_gaps = self.gaps.stream("decision")
        self.series.zones = [
            (z.id, [tuple(p) for p in z.polygon_xy_m], z.speed_limit_mps)  # type: ignore[misc]
            for z in m.policy.zones
        ]

    def on_input(self, kind: str, recv_ns: int, value: InputValue, core: Core) -> None:
        assert self.gaps is not None and self.state is not None and self.exposure is not None
        if type(value) is Pose:
            vx, vy, vz = value.velocity_mps
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            d = value.drone_id
            self._pose_gaps(d, recv_ns)
            self.state.on_pose(d, recv_ns, speed)
            p = value.position_m
            if self.stops is not None and self.stops.episodes:
                self.stops.on_pose(d, recv_ns, p, value.velocity_mps)
            elif self.stops is not None:
                self.stops.positions[d] = p
            self.series.latest_pose[d] = (p[0], p[1], speed)
        elif type(value) is Detections:
            self.gaps.feed(value.source_id, "detections", recv_ns)
            self.series.on_persons(value.persons)
        elif type(value) is Rejected:
            self.refusals.feed(kind, recv_ns, value)
        elif type(value) is StopRecord:
            if self.stops is not None:
                self.stops.on_stop_event(recv_ns, value)
        elif kind == "cmd_vel":
            self._command_gaps(getattr(value, "drone_id", "?"), recv_ns)

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        vals = LOGGED_FIELDS(logged)  # every compared field read once (FIELDS order)
        lx, ly, lz = vals[8], vals[9], vals[10]  # limited_velocity_mps
        out = math.sqrt(lx * lx + ly * ly + lz * lz)
        in_run = self.command.in_drop_run
        if rec is not None and rec.pending:  # re-decided with others: compared at on_flushed
            self.awaiting.append((logged, vals, out, rec, in_run))
        else:
            rec_cap, diff = row_check(logged, vals, rec)
            self.command.feed_row(logged, vals[1], rec_cap, diff, out, in_run)
        self._logged_checks(logged, vals[0], vals[1], out, vals[17])

    def on_flushed(self) -> None:
        """The rows of the stack just re-decided, in file order. A row reproduced exactly and
        within its cap (nearly all) is only counted; any other takes the full row check."""
        command, tol = self.command, OUTPUT_TOLERANCE_MPS
        clean = clean_in_run = 0
        for logged, vals, out, rec, in_run in self.awaiting:
            row = logged.row
            if row < rec.n and vals == rec.row(row) and out <= vals[1] + tol:
                clean += 1
                clean_in_run += in_run
                continue
            rec_cap, diff = row_check(logged, vals, rec)
            command.feed_row(logged, vals[1], rec_cap, diff, out, in_run)
        command.count_clean(clean, clean_in_run)
        self.awaiting.clear()

    def on_delegated(self, logged: Any, core: Core | None) -> None:
        lim = logged.limited_velocity_mps
        lx, ly, lz = lim.x, lim.y, lim.z
        out = math.sqrt(lx * lx + ly * ly + lz * lz)
        cap, drone = logged.cap_mps, logged.drone_id
        self._logged_checks(logged, drone, cap, out, logged.nearest_distance_m)
        pairing, tail = self.pairing, self.tail
        if pairing is None or tail is None:
            return
        pairing.push(logged.stamp_ns, drone, cap, out, self.command.in_drop_run)
        if not pairing.pushed & 1023:  # take what the second process has sent so far
            pairing.pair(tail.poll())
            while pairing.backlog > MAX_BACKLOG_ROWS:  # far ahead of it: wait for its checks
                batch = tail.wait()
                if batch is None:
                    break
                pairing.pair([batch])

    def _logged_checks(self, logged: Any, drone: str, cap: float, out: float, dist: float) -> None:
        """Every check of a logged decision that does not need its recomputation."""
        t_ns, binding = logged.stamp_ns, logged.binding
        self.episodes.feed_row(logged, drone, binding)
        if self.stops is not None and self.stops.episodes:
            self.stops.on_decision(drone, t_ns, binding)
        self.series.on_row(drone, t_ns, cap, out, dist)
        if self.state is not None and self.exposure is not None and self.gaps is not None:
            self.state.on_cap(drone, t_ns, cap)
            settled = binding == "force" and self.state.settled(drone, t_ns, cap)
            self.exposure.feed_row(logged, drone, t_ns, binding, settled, out)
            self._decision_gaps(drone, t_ns)

    def on_checkpoint(self, checkpoint: Any) -> None:
        return None

    def on_recorder_drops(self, record: Any, begin: bool) -> None:
        lost = int(getattr(record, "lost_records", 0))  # a RecorderGap's
        if self.gaps is not None and self.command.marks_drops:  # (a log from before: not)
            if begin:  # from the first drop, or a dead writer's last flush
                self.gaps.begin_drop_run(int(getattr(record, "since_ns", 0) or record.stamp_ns))
            else:
                self.gaps.end_drop_run(int(record.stamp_ns))
        self.command.on_recorder_drops(begin, lost, str(getattr(record, "reason", "")))

    def on_undecodable(self, path: Path, msg: LogMessage, error: str) -> None:
        self.undecodable += 1
        if len(self.undecodable_examples) < 10:
            self.undecodable_examples.append(
                {
                    "file": path.name,
                    "topic": msg.topic,
                    "schema": msg.schema,
                    "sequence": msg.sequence,
                    "log_time_ns": msg.log_time_ns,
                    "error": error,
                }
            )

    def on_file_end(self, path: Path, report: ReadReport) -> None:
        self._read_bytes += report.size_bytes
        if self.options.progress is not None:
            self.options.progress(self._read_bytes, self.total_bytes)
        self.files.append(
            {
                "file": str(path),
                "complete": report.complete,
                "messages": report.messages,
                "size_bytes": report.size_bytes,
                "recovered_bytes": report.parsed_bytes,
                "unreadable_bytes": report.lost_bytes,
                "error": report.error,
                "first_log_time_ns": report.first_log_time_ns,
                "last_log_time_ns": report.last_log_time_ns,
                "summary": report.summary(),
            }
        )


@dataclass
class _ChainedAuditor(_Auditor):
    """The one-process audit: the same pass also feeds every record to the chain."""

    def on_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        self.chain.feed_chunk(msgs, decode)  # type: ignore[union-attr]
        super().on_chunk(msgs, decode)


def _decision_gap_ns(session: Any, pose_timeout_ns: int) -> int:
    """The service publishes a drone's decision when it commands, and otherwise at least every
    `caps_keepalive_s` (fleet config): a decision stream is gapped past twice that."""
    try:
        keepalive_s = float(json.loads(session.config_json or "{}").get("caps_keepalive_s", 0.0))
    except (ValueError, TypeError, AttributeError):
        keepalive_s = 0.0
    return max(pose_timeout_ns, round(2.0 * keepalive_s * 1e9))


def _split_at_bytes(paths: list[Path]) -> int:
    """The head's share of the run's bytes, for the fleet size of the first file's session.
    Its cap model is built here too, before the fork, so that both processes share it."""
    n_drones = 0
    with open(paths[0], "rb") as f:
        reader = LogReader(f)
        first = next(reader.messages(), None)
        if first is not None and first.schema.endswith(".Session"):
            try:
                session = SchemaDecoder().decode(first.schema, first.data, reader.schema_data)
                n_drones = len(session.drones)
                build_core(session, reader.attachments)  # cached by logsession
            except Exception:  # the audit itself reports a broken session
                pass
    total = sum(Path(p).stat().st_size for p in paths)
    return round(head_fraction(n_drones) * total)


def audit_logs(paths: list[Path], options: AuditOptions | None = None) -> AuditResult:
    """Audit the logs among `paths` (files, or directories of *.mcap); the others are refused
    and listed with their reason in the report's `evidence`."""
    options = options or AuditOptions()
    given = [str(p) for p in paths]
    scr = screen(paths)
    paths = scr.readable
    job = None
    if options.chain_process and paths:
        job = TailJob(list(paths), options.keys, _split_at_bytes(list(paths)))
        if not job.runs:
            job = None
    if job is not None:
        a: _Auditor = _Auditor(options, None, tail=job)
        a.pairing = TailPairing(a.command)
    else:
        a = _ChainedAuditor(options, ChainVerifier(options.keys))
    a.total_bytes = sum(Path(p).stat().st_size for p in paths)
    split = Split(job.split_at_bytes, "head") if job else None
    try:
        LogReplay(paths, split=split, stack=STACK_BATCHES).run(a)
    except BaseException:
        if job is not None:
            job.cancel()
        raise
    if job is not None and a.pairing is not None:
        batches, a.chain = job.finish()
        a.pairing.pair(batches)
        if (problem := a.pairing.mismatch()) is not None:
            a.errors.append(problem)
    chain = a.chain
    assert chain is not None
    s = a.session
    unread = refuse_unread(a.files)
    read = [f for f in a.files if f["messages"]]
    rep: dict[str, Any] = {
        "evidence": {
            "given": given,
            "read": [f["file"] for f in read],
            "refused": scr.refused + unread,
        },
        "files": read,
        "session": None
        if s is None
        else {
            "session_id": s.session_id,
            "supervisor_id": s.supervisor_id,
            "supervisor_version": s.supervisor_version,
            "drones": [d.id for d in s.drones],
            "artifacts": [{"name": r.name, "sha256": r.sha256} for r in s.artifacts],
            "policy": a.core.model.policy.id if a.core else None,
        },
        "command_compliance": a.command.result(),
        "state_compliance": a.state.result() if a.state else {},
        "gaps": a.gaps.result() if a.gaps else {},
        "stale_inputs": a.episodes.result(),
        "refused_inputs": a.refusals.result(),
        "exposure": a.exposure.result() if a.exposure else {},
        "stops": a.stops.result() if a.stops else {},
        "hash_chain": chain.verdict(),
        "undecodable_records": {"count": a.undecodable, "examples": a.undecodable_examples},
        "errors": a.errors,
    }
    verdict, reasons = decide_verdict(rep)
    rep["verdict"] = verdict
    rep["reasons"] = reasons
    return AuditResult(verdict, reasons, rep, a.series, a.core, 2 if job and job.forked else 1)
