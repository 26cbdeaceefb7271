"""One pass over a log: rebuild the core, replay the inputs, re-decide every logged batch.

`LogReplay.run(visitor)` reads each file in turn (truncation tolerant), decodes with the
log's own schemas, applies inputs to the state exactly as the service did (same values, same
`recv_ns`, same order) and, at the first logged row of each decision batch, calls `decide` at
the logged decision time. The visitor sees every raw message (for the hash chain), every
input, and every logged decision next to its recomputed batch. With a `Split` the pass
re-decides only the log's head or its tail (the audit's two processes, `replay.split`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from google.protobuf.message import DecodeError

from replay.apply import BY_SCHEMA, apply_input
from replay.compare import FIELDS, LOGGED_FIELDS, Recomputed, batch_rows, decision_diff
from replay.decode import INPUT_DECODERS, Decoded, InputValue, SchemaDecoder
from replay.logsession import Core, build_core
from replay.reader import LogMessage, LogReader, ReadReport
from replay.split import Split
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.instants import Instant, decide_stacked
from supervisor.core.stopped import apply_stops
from supervisor.recording import decision_columns, input_columns

__all__ = [
    "FIELDS",
    "LOGGED_FIELDS",
    "STACK_BATCHES",
    "LogReplay",
    "Recomputed",
    "Visitor",
    "apply_input",
    "decision_diff",
]


def _stopped(core: Core, batch: DecisionBatch, subset: list[int] | None) -> DecisionBatch:
    """The batch with the log's active operator stops laid over it, as the service did."""
    if not core.stops.stops:
        return batch
    pos = core.fleet.position_m if subset is None else core.fleet.position_m[subset]
    return apply_stops(batch, pos, core.stops.active(), core.land_speed_mps)


class Visitor:
    """What a pass over a log tells its observer; every hook defaults to doing nothing, so a
    visitor overrides only the ones it needs."""

    def on_file(self, path: Path, reader: LogReader) -> None:
        return None

    def on_message(self, msg: LogMessage, decoded: Any) -> None:
        return None

    def on_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        """A chunk's records, before any of them is handled; `decode(msg)` parses one with the
        log's schema. For visitors that want every raw record (the hash chain): cheaper per
        record than `on_message`."""
        return None

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        return None

    def on_input(self, kind: str, recv_ns: int, value: InputValue, core: Core) -> None:
        return None

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        return None

    def on_delegated(self, logged: Any, core: Core | None) -> None:
        """A logged decision of the tail, re-decided by the other process (`split`)."""
        return None

    def on_checkpoint(self, checkpoint: Any) -> None:
        return None

    def on_recorder_drops(self, record: Any, begin: bool) -> None:
        """A run of records the recorder dropped begins (`RecorderDropsBegin`), or ends with
        its resync (`RecorderResync`, already applied to the state): the decisions between
        the two may have been made on inputs the log lacks. Met in every phase of a split."""
        return None

    def on_flushed(self) -> None:
        """Every `Recomputed` given to `on_decision` so far is filled (`LogReplay(stack=)`)."""
        return None

    def on_undecodable(self, path: Path, msg: LogMessage, error: str) -> None:
        """A record that does not parse with the log's own schema: skipped by the pass (its
        bytes still reach `on_chunk` and `on_message`, for the hash chain)."""
        return None

    def on_file_end(self, path: Path, report: ReadReport) -> None:
        return None


# Logged batches re-decided per vectorized call (`decide_stacked`) by the audit and `replay`:
# 50 20-drone batches take ~90 us each stacked, ~300 us one at a time.
STACK_BATCHES = 50

# How a schema's records are handled. Codes below _DECISION can be the split record.
# _DECISIONS: a batch's rows as columns (the per-batch format), handled as its `Decision` rows;
# _RUN: a run of poses or commands as columns, handled as its `Pose` or `VelocityCommand`
# records (`input_columns.RUNS`).
# _DROPS_BEGIN, _GAP, _RESYNC: where the recorder's full queue began to drop records, or a
# restarted writer's gap, and the resync that ends the run (supervisor/recording/drop_runs.py).
_INPUT, _RUN, _SESSION, _OTHER, _DECISION, _DECISIONS, _CHECKPOINT, _SNAPSHOT = range(8)
_DROPS_BEGIN, _RESYNC, _GAP = 8, 9, 10
_CODES = {
    "Session": _SESSION,
    "Decision": _DECISION,
    "Decisions": _DECISIONS,
    "Checkpoint": _CHECKPOINT,
    "Snapshot": _SNAPSHOT,
    "RecorderDropsBegin": _DROPS_BEGIN,
    "RecorderResync": _RESYNC,
    "RecorderGap": _GAP,
}
# (code, the schema class's FromString, the input decoder and applier for input schemas)
# (an _INPUT's decoder gives its Decoded; a _RUN's a list of Decoded, one per input of the run)
_Kind = tuple[
    int,
    Callable[[bytes], Any],
    Callable[[Any], Any] | None,
    Callable[[Core, int, Any], None] | None,
]


@dataclass
class LogReplay:
    paths: Sequence[Path]
    decoder: SchemaDecoder = field(default_factory=SchemaDecoder)
    redecide: bool = True  # False: rebuild state only (viewers), no decide per batch
    reports: list[ReadReport] = field(default_factory=list)
    split: Split | None = None  # re-decide only the head or the tail (replay.split)
    # > 1: re-decide this many logged batches at a time in one vectorized call
    # (`decide_stacked`); `on_decision` then gets a pending `Recomputed`, filled by the next
    # `on_flushed`. The same decisions, bit for bit; for visitors that can wait (the audit).
    stack: int = 1
    undecodable: int = 0  # records that did not parse with their schema (skipped)

    def run(self, visitor: Visitor) -> None:
        core: Core | None = None
        session_id = None
        split = self.split
        head = split is not None and split.head
        tail = split is not None and not split.head
        # 0: before the split record (or no split); 1: after it, in the batch it interrupted;
        # 2: from the first batch after the split record on (the tail's)
        phase = 0
        watch = split is not None  # still looking for the split record
        split_at = split.at_bytes if split is not None else 0
        base_bytes = 0  # the size of the files before this one
        feed = type(visitor).on_message is not Visitor.on_message  # raw records wanted
        chunked = type(visitor).on_chunk is not Visitor.on_chunk
        inputs_seen = type(visitor).on_input is not Visitor.on_input
        on_message, on_input = visitor.on_message, visitor.on_input
        on_decision, on_delegated = visitor.on_decision, visitor.on_delegated
        redecide = self.redecide
        pending: list[tuple[Recomputed, Instant]] = []
        pending_core: Core | None = None

        def flush() -> None:
            if pending and pending_core is not None:
                instants = [inst for _, inst in pending]
                stacked = decide_stacked(pending_core.model, instants, pending_core.timeouts)
                table = batch_rows(stacked.batch)  # every instant's rows, built at once
                for k, (rec, _) in enumerate(pending):
                    rec.fill_stacked(stacked, k, table)
                pending.clear()
                visitor.on_flushed()

        for path in self.paths:
            with open(path, "rb") as f:
                reader = LogReader(f)
                visitor.on_file(Path(path), reader)
                batch_seq = -1  # the batch last re-decided
                seen_seq = -1  # the batch of the last decision met (for the split)
                last_skipped: LogMessage | None = None  # the tail's last undecoded decision
                rec: Recomputed | None = None
                fresh = False  # the core was built from this file's Session (audited alone)
                # the file before this one was cut (its writer died): the inputs lost with it
                # are missing from the state carried over, and this file's Snapshot holds them
                after_cut = bool(self.reports) and not self.reports[-1].complete
                kinds: dict[str, _Kind] = {}  # schema name -> how to handle it, this file
                decode = self._decoding(kinds, reader)
                for msgs in reader.chunks():
                    if chunked:
                        visitor.on_chunk(msgs, decode)
                    for msg in msgs:
                        kind = kinds.get(msg[1]) or self._kind(kinds, msg[1], reader)
                        code = kind[0]
                        if (
                            watch
                            and code < _DECISION
                            and base_bytes + reader.chunk_offset_bytes >= split_at
                        ):
                            phase, watch = 1, False
                            if last_skipped is not None:
                                try:
                                    seen_seq = self._decode(kinds, last_skipped, reader).batch_seq
                                except DecodeError:  # the head skips it too; its batch unknown
                                    seen_seq = -2
                        if code in (_DECISION, _DECISIONS) and tail and phase == 0:
                            last_skipped = msg  # the head's: decoded only if the split follows
                            if feed:
                                on_message(msg, None)
                            continue
                        try:
                            m = kind[1](msg[4])
                            rows = decision_columns.rows(m) if code == _DECISIONS else (m,)
                            run: list[Decoded] = kind[2](m) if code == _RUN else []  # type: ignore[misc]
                        except (
                            DecodeError,
                            decision_columns.ColumnsError,
                            input_columns.ColumnsError,
                        ) as exc:
                            self.undecodable += 1
                            if feed:
                                on_message(msg, None)
                            visitor.on_undecodable(Path(path), msg, f"{exc}")
                            continue
                        if feed:
                            on_message(msg, m)
                        if code == _INPUT:
                            if core is not None:
                                what, recv_ns, value = kind[2](m)  # type: ignore[misc]
                                if phase < 2 or not head:  # the head decides nothing more
                                    kind[3](core, recv_ns, value)  # type: ignore[misc]
                                if inputs_seen:
                                    on_input(what, recv_ns, value, core)
                        elif code == _RUN:
                            if core is not None:
                                applies, apply = phase < 2 or not head, kind[3]
                                for what, recv_ns, value in run:  # each as its own record
                                    if applies:
                                        apply(core, recv_ns, value)  # type: ignore[misc]
                                    if inputs_seen:
                                        on_input(what, recv_ns, value, core)
                        elif code in (_DECISION, _DECISIONS):
                            for m in rows:  # a Decisions record: each of its rows in turn
                                bseq = m.batch_seq
                                if bseq != seen_seq:
                                    seen_seq = bseq
                                    if phase == 1:
                                        phase = 2
                                if phase == 2 and head:
                                    if pending:  # the head's share ends: its rows come first
                                        flush()
                                    on_delegated(m, core)
                                    continue
                                if phase < 2 and tail:
                                    continue  # a row of the batch the head re-decides
                                if redecide and core is not None and bseq != batch_seq:
                                    batch_seq = bseq
                                    det = core.detections.snapshot(m.stamp_ns)
                                    subset = (
                                        list(m.subset_rows) or None
                                    )  # a batch for part of the fleet
                                    if self.stack > 1 and not core.stops.stops:
                                        if core is not pending_core:
                                            flush()
                                            pending_core = core
                                        fleet = core.fleet
                                        copy = (
                                            fleet.copy() if subset is None else fleet.take(subset)
                                        )
                                        rec = Recomputed(None)
                                        pending.append((rec, Instant(copy, det, m.stamp_ns)))
                                        if len(pending) >= self.stack:
                                            flush()
                                    else:
                                        flush()  # the batches before this one come first
                                        batch = decide(
                                            core.model,
                                            core.fleet,
                                            det,
                                            m.stamp_ns,
                                            core.timeouts,
                                            subset,
                                        )
                                        rec = Recomputed(_stopped(core, batch, subset))
                                on_decision(m, rec if core is not None else None, core)
                        elif code == _CHECKPOINT:
                            visitor.on_checkpoint(m)
                        elif code == _RESYNC:
                            # the inputs a run of drops took from the log, as the service met
                            # them: applied where an input would be
                            if core is not None and (phase < 2 or not head):
                                self._apply_snapshot(core, m, msg.schema, reader)
                            visitor.on_recorder_drops(m, False)
                        elif code in (_DROPS_BEGIN, _GAP):
                            # a restarted writer's gap begins a run too: the items queued
                            # behind its Snapshot were decided before it (drop_runs.py)
                            visitor.on_recorder_drops(m, True)
                        elif code == _SNAPSHOT:
                            # a rotated file's input state: needed when the files before it
                            # were not replayed, or were cut by a writer that died (the state
                            # then lacks what was lost with it); otherwise the state holds it
                            if (
                                (fresh or after_cut)
                                and core is not None
                                and (phase < 2 or not head)
                            ):
                                self._apply_snapshot(core, m, msg.schema, reader)
                            fresh = False
                        elif code == _SESSION:
                            if m.session_id != session_id or core is None:
                                # a new session (not a rotation of the one in progress): new state
                                session_id, core = m.session_id, None
                            error = None
                            if core is None:
                                core, error = self._core(m, reader)
                                fresh = True
                            visitor.on_session(m, core, error)
                self.reports.append(reader.report)
                visitor.on_file_end(Path(path), reader.report)
                base_bytes += reader.report.size_bytes
        flush()

    def _apply_snapshot(self, core: Core, snap: Any, schema: str, reader: LogReader) -> None:
        """Apply a `Snapshot`'s records (inputs of the files before) to a fresh core, or a
        `RecorderResync`'s (inputs a run of drops took) to the core as it is, in order; each
        decoded with the log's own schemas (every schema is in the one descriptor set)."""
        package = schema.rsplit(".", 1)[0]
        data = reader.schema_data[schema]
        for e in snap.entries:
            name = f"{package}.{e.schema}"
            to_value = INPUT_DECODERS.get(e.schema)
            apply = BY_SCHEMA.get(e.schema)
            if to_value is None or apply is None:
                continue
            try:
                m = self.decoder.message_class(name, {name: data}).FromString(e.data)
            except DecodeError:
                self.undecodable += 1
                continue
            _what, recv_ns, value = to_value(m)
            apply(core, recv_ns, value)

    def _kind(self, kinds: dict[str, _Kind], schema: str, reader: LogReader) -> _Kind:
        short = schema.rsplit(".", 1)[-1]
        parse = self.decoder.message_class(schema, reader.schema_data).FromString
        runs = input_columns.RUNS.get(short)
        if runs is not None:  # a run of inputs as columns: its inputs, applied as their own
            inputs, each = runs
            kinds[schema] = (_RUN, parse, inputs, BY_SCHEMA[each])
            return kinds[schema]
        to_value = INPUT_DECODERS.get(short)
        apply = BY_SCHEMA.get(short) if to_value is not None else None
        code = _CODES.get(short, _INPUT if apply is not None else _OTHER)
        kind = kinds[schema] = (code, parse, to_value, apply)
        return kind

    def _decoding(self, kinds: dict[str, _Kind], reader: LogReader) -> Callable[[LogMessage], Any]:
        def decode(msg: LogMessage) -> Any:
            return self._decode(kinds, msg, reader)

        return decode

    def _decode(self, kinds: dict[str, _Kind], msg: LogMessage, reader: LogReader) -> Any:
        return (kinds.get(msg.schema) or self._kind(kinds, msg.schema, reader))[1](msg.data)

    def _core(self, session: Any, reader: LogReader) -> tuple[Core | None, str | None]:
        from replay.logsession import SessionError

        try:
            # attachments precede the first chunk; read lazily in case a writer reorders them
            return build_core(session, reader.attachments), None
        except (SessionError, ValueError) as exc:
            return None, str(exc)
