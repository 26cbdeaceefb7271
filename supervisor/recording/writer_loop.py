"""The recorder's writing side: messages from the recorder in, MCAP files out.

`serve(conn, ...)` runs in the recorder's writer process (`process_main`; the service's
placement: its work never takes the decision process's interpreter) or on a thread (in-process
tools and tests).
It owns the `LogWriter`: every record is encoded, hash-chained, compressed and written here,
from the plain values `transfer` packs.

Messages in (marshal, from `Recorder`): ("I", now_ns, dropped, [packed items]), ("F", now_ns,
dropped, token) flush now and answer, ("S", now_ns, dropped) finish and answer. Messages out:
("ready", first_file) or ("failed", error) once at start; ("flushed", token, progress) after
every flush (periodic ones have token None); ("closed", progress) at the end. `progress` is
(items written and flushed, records written, files, chain head at that checkpoint, file seq,
error or None). A closed pipe (the recorder's process died) ends the loop as a stop would; in
the writer process a parent death also kills it (PR_SET_PDEATHSIG), so a SIGKILL of the
supervisor loses what the last flush had not written, as an in-process recorder would.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pickle
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from supervisor import heap
from supervisor.recording import input_columns, transfer
from supervisor.recording.config import RecorderConfig
from supervisor.recording.encoding import GAP_TOPIC
from supervisor.recording.schemas import RecorderGapMsg
from supervisor.recording.session import SessionInfo
from supervisor.recording.writer import LogWriter

PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Resume:
    """Where a restarted writer picks up: the next file of the same session, linked to the
    last checkpoint the dead writer flushed, and the loss it must record."""

    session_start_ns: int  # names the session's files
    file_seq: int
    prev_hash: bytes
    prev_file: str
    lost_items: int
    lost_since_ns: int
    reason: str
    # the last accepted input and refusal of every key, in arrival order: the new file's
    # Snapshot record is made of them, so it audits alone like any rotated file
    state: list[Any]


def die_with_parent(parent_pid: int) -> None:
    """Linux: this process gets SIGKILL when its parent dies (best effort elsewhere)."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the prctl took effect
        os._exit(1)


def process_main(fd: int, parent_pid: int) -> None:
    """The writer process's entry point: `python -m supervisor.recording.writer_loop FD PID`.
    The first message on the socket FD is the pickled (recorder config JSON, SessionInfo,
    session id, start_ns, Resume or None)."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the supervisor, which stops us
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # past a file-size limit (ulimit -f) a write fails with EFBIG, as on a full disk, and the
    # writer ends as it does there (`_Loop._fail`), rather than the signal killing it
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    conn = Connection(fd)
    config_json, session, session_id, start_ns, resume = pickle.loads(conn.recv_bytes())
    config = RecorderConfig.model_validate_json(config_json)
    serve(conn, config, session, session_id, start_ns, resume, freeze_heap=True)


def serve(
    conn: Connection,
    config: RecorderConfig,
    session: SessionInfo,
    session_id: str,
    start_ns: int,
    resume: Resume | None = None,
    monotonic_s: Callable[[], float] = time.monotonic,
    freeze_heap: bool = False,
) -> None:
    """Open the log and write what `conn` brings until a stop or EOF. `freeze_heap`: the
    writer process's own collector settings (`heap.freeze_startup_heap`), once the log is
    open; a thread in another's process leaves them alone."""
    writer: LogWriter | None = None
    try:
        first_ns = start_ns if resume is None else resume.session_start_ns
        writer = LogWriter(config, session, session_id, first_ns, config.load_signing_key())
        if resume is not None:
            writer.resume_after(resume.file_seq, resume.prev_hash, resume.prev_file)
            for rank, item in enumerate(resume.state):
                for topic, log_time_ns, message, data in transfer.unpack(item):
                    writer.snapshot.observe(
                        (topic, log_time_ns, message, data, resume.file_seq, rank)
                    )
        first = writer.open_next(start_ns)
        if resume is not None:
            writer.write(_gap_record(resume, start_ns))
    except Exception as exc:
        if writer is not None:
            writer.discard_unstarted()
        conn.send_bytes(transfer.dumps(("failed", f"{type(exc).__name__}: {exc}")))
        return
    conn.send_bytes(transfer.dumps(("ready", str(first))))
    if freeze_heap:
        heap.freeze_startup_heap()
    try:
        _Loop(conn, writer, config, start_ns, monotonic_s).run()
    finally:
        conn.close()  # the recorder reads the replies sent, then the end of the pipe


def _gap_record(r: Resume, now_ns: int) -> tuple[str, int, str, bytes]:
    m = RecorderGapMsg(
        stamp_ns=now_ns,
        lost_records=r.lost_items,
        since_ns=r.lost_since_ns,
        previous_file=r.prev_file,
        reason=r.reason,
    )
    return GAP_TOPIC, now_ns, "RecorderGap", m.SerializeToString()


# a run's tag -> its record (`input_records = "per_batch"`)
_RUN_RECORD = {"C": input_columns.encode_commands, "P": input_columns.encode_poses}
_RUN_MIN = input_columns.RUN_MIN


class _Loop:
    def __init__(
        self,
        conn: Connection,
        writer: LogWriter,
        config: RecorderConfig,
        start_ns: int,
        monotonic_s: Callable[[], float],
    ) -> None:
        self.conn = conn
        self.writer = writer
        self.interval_s = config.flush_interval_s
        self.unpacker = transfer.Unpacker(
            config.decision_records == "per_batch", lambda: writer.file_seq
        )
        self.runs = config.input_records == "per_batch"
        self.mono = monotonic_s
        self.now_ns = start_ns  # the recorder's clock, as last told
        self.now_at = monotonic_s()
        self.dropped = 0
        self.items = 0  # items written so far
        self.flushed_items = 0
        self.error: str | None = None

    def _now(self) -> int:
        """The recorder's clock advanced by the time since it was last told."""
        return self.now_ns + round((self.mono() - self.now_at) * 1e9)

    def _progress(self) -> tuple[Any, ...]:
        w = self.writer
        return (self.flushed_items, w.records_written, [str(f) for f in w.files],
                w.chain_head, w.file_seq, self.error)  # fmt: skip

    def _flush(self, token: Any) -> None:
        if self.error is None:
            try:
                now = self._now()
                self.writer.flush(now, self.dropped)
                self.writer.maybe_rotate(now, self.dropped)
                self.flushed_items = self.items
            except Exception as exc:  # a disk error: the loop ends (`run`), reported
                self.error = f"{type(exc).__name__}: {exc}"
                return
        self._reply(("flushed", token, self._progress()))

    def _write(self, items: list[Any]) -> None:
        """Write the records of `items`. Commands and poses, nearly every item, are encoded
        (`encoding.KeyedRecords`) and written here without `Unpacker.unpack`'s call and
        one-record list, and the count is kept in a local. With the rest of issue 20's writer
        changes (figures in `LogWriter.write`, `KeyedRecords`, `decision_columns.encode_batch`)
        the writer's CPU per served command went 14.6 / 13.9 -> 12.0 / 11.1 µs at 100 commands
        an iteration, 13.2 / 12.5 -> 10.2 / 10.3 at 500, 20.6 / 21.3 -> 19.2 / 17.7 at 10
        (`python -m supervisor.recording.bench_writer --batch K --stages`, 500 drones, best of
        5, two interleaved rounds, the same digests).

        With `input_records = "per_batch"` each run of consecutive poses, and of consecutive
        commands, is one `Poses` or `Commands` record (`input_columns`; a run of fewer than
        RUN_MIN, its per-input records), written when an item of another kind, or the end of
        `items`, ends the run: the records keep the order the service applied the inputs in,
        and a flush (a message of its own) never finds a run held back."""
        if self.error is not None:
            return
        if self.runs:
            self._write_runs(items)
            return
        done = 0
        try:
            write, unpacker = self.writer.write, self.unpacker
            command, pose, unpack = unpacker.command, unpacker.pose, unpacker.unpack
            for item in items:
                tag = item[0]
                if tag == "C":
                    write(command(item))
                elif tag == "P":
                    write(pose(item))
                else:
                    for rec in unpack(item):
                        write(rec)
                done += 1
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.items += done

    def _write_runs(self, items: list[Any]) -> None:
        """`_write` with poses and commands in runs, each run one record (a run shorter than
        `input_columns.RUN_MIN` one record per input, which costs less)."""
        done = 0
        run: list[Any] = []
        run_tag = ""
        try:
            write, unpack = self.writer.write, self.unpacker.unpack
            for item in items:
                tag = item[0]
                if tag == run_tag:
                    run.append(item)
                    continue
                if run:
                    self._run(run_tag, run)
                    done += len(run)
                if tag == "C" or tag == "P":
                    run, run_tag = [item], tag
                    continue
                run, run_tag = [], ""
                for rec in unpack(item):
                    write(rec)
                done += 1
            if run:
                self._run(run_tag, run)
                done += len(run)
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.items += done

    def _run(self, tag: str, run: list[Any]) -> None:
        write = self.writer.write
        if len(run) >= _RUN_MIN:
            write(_RUN_RECORD[tag](run))
            return
        one = self.unpacker.command if tag == "C" else self.unpacker.pose
        for item in run:
            write(one(item))

    def run(self) -> None:
        deadline = self.mono() + self.interval_s
        while True:
            try:
                ready = self.conn.poll(max(0.0, deadline - self.mono()))
                msg = transfer.loads(self.conn.recv_bytes()) if ready else None
            except (EOFError, OSError):  # the recorder's side is gone: finish as a stop would
                msg = ("S", self._now(), self.dropped)
            if msg is not None:
                tag = msg[0]
                self.now_ns, self.now_at, self.dropped = msg[1], self.mono(), msg[2]
                if tag == "I":
                    self._write(msg[3])
                elif tag == "F":
                    self._flush(msg[3])
                    deadline = self.mono() + self.interval_s
                elif tag == "S":
                    break
            if self.mono() >= deadline:
                self._flush(None)
                deadline = self.mono() + self.interval_s
            if self.error is not None:
                self._fail()
                return
        try:
            self.writer.close(self._now(), self.dropped)
            self.flushed_items = self.items
        except Exception as exc:
            self.error = self.error or f"{type(exc).__name__}: {exc}"
        self._reply(("closed", self._progress()))

    def _fail(self) -> None:
        """A write or flush failed (a full or failing disk): the file is given up, cut, and
        the recorder told why; it counts what this writer had not flushed and starts the
        next one (`WriterLink._replace`). Reading on and dropping every later item, as
        this loop once did, lost them uncounted and wrote nothing once the disk had room."""
        self.writer.abandon()
        self._reply(("failed", self._progress()))

    def _reply(self, message: Any) -> None:
        with contextlib.suppress(OSError):  # gone: the next read ends the loop
            self.conn.send_bytes(transfer.dumps(message))


if __name__ == "__main__":
    process_main(int(sys.argv[1]), int(sys.argv[2]))
