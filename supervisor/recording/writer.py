"""`LogWriter`: hash-chained MCAP files with bounded chunks, checkpoints and rotation.

Single-threaded: whoever drives it (the recorder's writer thread, or a writer process) owns
it. Each file starts with a `Session` record and the artifacts in force (attachments), and a
rotated file then with a `Snapshot` of the input state so far (derived here from the records
written, `snapshot.StateSnapshot`), so every file audits on its own; its chain starts from the
previous file's final hash, so a set of rotated files audits as one.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from supervisor.recording import chain, schemas
from supervisor.recording.config import RecorderConfig
from supervisor.recording.encoding import CHECKPOINT_TOPIC, SESSION_TOPIC, SNAPSHOT_TOPIC, Record
from supervisor.recording.mcap_out import ChunkedWriter
from supervisor.recording.session import SessionInfo
from supervisor.recording.signing import SCHEME, Signer, signed_message
from supervisor.recording.snapshot import Entry, StateSnapshot

PROFILE = "fleetsafe"


def utc_stamp(ns: int) -> str:
    """Sortable UTC stamp for file names: 20261212T074452.123Z."""
    t = datetime.fromtimestamp(ns / 1e9, tz=UTC)
    return t.strftime("%Y%m%dT%H%M%S.") + f"{t.microsecond // 1000:03d}Z"


def file_name(prefix: str, session_start_ns: int, seq: int) -> str:
    return f"{prefix}-{utc_stamp(session_start_ns)}-{seq:05d}.mcap"


class _Topic:
    """What `LogWriter.write` keeps per topic: its chain link's prepared part, the message
    name and snapshot observer of its first record, the log time last written on it and its
    channel id in file `file_seq` (registered again at its first record in a later file)."""

    __slots__ = ("channel", "file_seq", "last_ns", "link", "message", "observe")

    def __init__(
        self,
        link: chain.TopicLink,
        message: str,
        observe: Callable[[Entry], None] | None,
        last_ns: int,
        channel: int,
        file_seq: int,
    ) -> None:
        self.link, self.message, self.observe = link, message, observe
        self.last_ns, self.channel, self.file_seq = last_ns, channel, file_seq


class LogWriter:
    def __init__(
        self,
        config: RecorderConfig,
        session: SessionInfo,
        session_id: str,
        start_ns: int,
        key: bytes | Ed25519PrivateKey | None,
    ) -> None:
        """`key`: what `config.load_signing_key()` gives: an Ed25519 private key (checkpoints
        signed, `signing.py`), HMAC key bytes, or None (chain only)."""
        self.config = config
        self.session = session
        self.session_id = session_id
        self.start_ns = start_ns
        self.key: bytes | None = None  # the HMAC key
        self.signer: Signer | None = None
        self._set_key(key)
        if config.directory is None:
            raise ValueError("recording.directory is not set")
        self.directory: Path = config.directory
        self.files: list[Path] = []
        self.records_written = 0
        self._seq = -1
        self._prev_hash = b""
        self._stream: IO[bytes] | None = None
        self._mcap: ChunkedWriter | None = None
        self._chain = chain.HashChain(b"")
        self._schemas: dict[str, int] = {}  # this file's, by message name
        # topic -> what `write` keeps for it, across files. MCAP log times never go backwards
        # on a channel: a refusal stamped before the previous one is written at that one's
        # time (its own recv_ns field keeps when it arrived)
        self._topics: dict[str, _Topic] = {}
        self._file_start_ns = start_ns
        self._resumed_from = ""
        self.snapshot = StateSnapshot()  # what the records written so far leave in the core
        self.directory.mkdir(parents=True, exist_ok=True)

    @property
    def chain_head(self) -> bytes:
        """The hash chain's head: at a checkpoint, what that checkpoint signs."""
        return self._chain.head

    @property
    def file_seq(self) -> int:
        return self._seq

    def resume_after(self, file_seq: int, prev_hash: bytes, prev_file: str) -> None:
        """Before the first `open_next`: continue a session whose writer died. The next file is
        `file_seq + 1`, its chain starts from `prev_hash` (the dead writer's last flushed
        checkpoint) and its Session record names `prev_file`."""
        self._seq = file_seq
        self._prev_hash = prev_hash
        self._resumed_from = prev_file

    def _set_key(self, key: bytes | Ed25519PrivateKey | None) -> None:
        if isinstance(key, Ed25519PrivateKey):
            self.key, self.signer = None, Signer(key)
        else:
            self.key, self.signer = key, None

    def _scheme(self) -> tuple[str, str]:
        """(signing scheme, key id) written into the Session record and the metadata."""
        if self.signer is not None:
            return SCHEME, self.signer.fingerprint
        if self.key is not None:
            return "hmac-sha256", self.config.key_id()
        return "", ""

    def rotate_signing_key(self, key: Ed25519PrivateKey, now_ns: int, dropped: int) -> None:
        """Sign with `key` from now on: a checkpoint signed by the old key closes its span,
        and every later checkpoint says it is signed by the new one."""
        if self._mcap is not None:
            self.flush(now_ns, dropped)
        self._set_key(key)

    # ------------------------------------------------------------------ files

    def open_next(self, now_ns: int) -> Path:
        self._seq += 1
        path = self.directory / file_name(self.config.file_prefix, self.start_ns, self._seq)
        self._stream = open(path, "xb")  # noqa: SIM115 - closed in _finish
        self._mcap = ChunkedWriter(
            self._stream,
            chunk_size=self.config.chunk_size_bytes,
            compression=self.config.compression,
            message_index=self.config.message_index,
        )
        self._mcap.start(profile=PROFILE, library="fleetsafe-recorder")
        self._schemas.clear()  # and every topic's channel: registered at its first record
        self._chain = chain.HashChain(chain.genesis(self.session_id, self._seq, self._prev_hash))
        self._file_start_ns = now_ns
        prev = self.files[-1].name if self.files else self._resumed_from
        self.files.append(path)
        msg = self.session.message(
            self.session_id,
            self._seq,
            now_ns,
            self.config.model_dump_json(),
            prev,
            self._prev_hash,
        )
        scheme, key_id = self._scheme()
        msg.signing_scheme = scheme
        msg.signing_key_fingerprint = key_id if self.signer is not None else ""
        self.write((SESSION_TOPIC, now_ns, "Session", msg.SerializeToString()))
        if self._seq > 0:
            self.write(
                (SNAPSHOT_TOPIC, now_ns, "Snapshot", self.snapshot.message(self._seq, now_ns))
            )
            run = self.snapshot.open_run
            if run is not None:  # rotated inside a run of drops: this file is inside it too
                self.write((run[0], now_ns, run[2], run[3]))
        for art in self.session.artifacts:
            self._mcap.add_attachment(now_ns, now_ns, art.attachment_name, art.media_type, art.data)
        self._mcap.add_metadata(
            "fleetsafe.session",
            {
                "session_id": self.session_id,
                "file_seq": str(self._seq),
                "supervisor_id": self.session.supervisor_id,
                "supervisor_version": self.session.supervisor_version,
                "signing_key_id": key_id,
                **{f"sha256:{a.attachment_name}": a.sha256 for a in self.session.artifacts},
            },
        )
        self.flush(now_ns, 0)
        return path

    def _finish(self, now_ns: int, dropped: int) -> None:
        if self._mcap is None or self._stream is None:
            return
        self.checkpoint(now_ns, dropped, final=True)
        self._prev_hash = self._chain.head
        self._mcap.finish()
        self._stream.flush()
        if self.config.fsync:
            os.fsync(self._stream.fileno())
        self._stream.close()
        self._mcap = None
        self._stream = None

    def abandon(self) -> None:
        """Give up the file in progress after a write failed (a full disk): its descriptor is
        closed, what could not be written is not retried, and the file stays cut, as a crash
        leaves it (the audit names its unverified tail)."""
        stream, self._stream, self._mcap = self._stream, None, None
        if stream is None:
            return
        raw = getattr(stream, "raw", None)  # closed first: what is buffered is never written
        if raw is not None:
            with contextlib.suppress(OSError, ValueError):
                raw.close()
        with contextlib.suppress(OSError, ValueError):
            stream.close()

    def discard_unstarted(self) -> None:
        """A writer whose start failed (`writer_loop.serve`, e.g. on a full disk): the file it
        opened holds no flushed checkpoint, so nothing in it is evidence. It is removed, and
        its name is free for the next writer of the session."""
        opened = self.files[-1] if self._stream is not None and self.files else None
        self.abandon()
        if opened is not None:
            with contextlib.suppress(OSError):
                opened.unlink()

    def close(self, now_ns: int, dropped: int) -> None:
        self._finish(now_ns, dropped)

    def maybe_rotate(self, now_ns: int, dropped: int) -> bool:
        if self._stream is None:
            return False
        too_big = self._stream.tell() >= self.config.rotate_max_bytes
        too_old = (now_ns - self._file_start_ns) >= self.config.rotate_max_duration_s * 1e9
        if not (too_big or too_old):
            return False
        self._finish(now_ns, dropped)
        self.open_next(now_ns)
        return True

    # ------------------------------------------------------------------ records

    def _channel(self, topic: str, message: str) -> int:
        """Register `topic`'s channel in this file (and its schema, at its first channel)."""
        assert self._mcap is not None
        sid = self._schemas.get(message)
        if sid is None:
            sid = self._mcap.register_schema(
                schemas.full_name(message), "protobuf", schemas.SCHEMA_DATA
            )
            self._schemas[message] = sid
        return self._mcap.register_channel(topic, "protobuf", sid)

    def write(self, record: Record) -> None:
        """Chain `record`, add it to the chunk in progress and to the snapshot's state.

        Everything kept per topic is one `_Topic`, found with one lookup per record: the log
        time last written on it, its channel in this file, its chain link's prepared part
        (`chain.TopicLink`) and the snapshot's observer for it (`StateSnapshot.observer`),
        where this took five lookups, a `topic.encode()` and the snapshot's dispatch per
        record. Same records, links and chunks: the files' SHA-256 is unchanged.
        What it pays for: with the one-call links (`chain.TopicLink`) and channel records
        serialized once (`mcap_out.ChunkedWriter`), the writer's "LogWriter.write" went 5.1 /
        5.0 -> 4.3 / 4.2 µs per served command at 100 commands an iteration, 4.8 / 5.4 -> 4.1
        / 4.3 at 500 (`python -m supervisor.recording.bench_writer --batch K --stages`, 500
        drones, best of 5, two interleaved rounds)."""
        topic, log_time_ns, message, data = record
        tp = self._topics.get(topic)
        if tp is None:
            self._write_first(record)
            return
        if log_time_ns < tp.last_ns:  # never backwards on a channel (see _topics)
            log_time_ns = tp.last_ns
        else:
            tp.last_ns = log_time_ns
        if tp.file_seq != self._seq:  # its first record in this file
            tp.channel, tp.file_seq = self._channel(topic, message), self._seq
        seq = self._chain.add_on(tp.link, log_time_ns, data)
        mcap = self._mcap
        assert mcap is not None
        mcap.add_message(tp.channel, log_time_ns, data, seq)
        self.records_written += 1
        observe = tp.observe if message == tp.message else self.snapshot.observer(topic, message)
        if observe is not None:
            observe((topic, log_time_ns, message, data, self._seq, seq))

    def _write_first(self, record: Record) -> None:
        """`write` of a topic's first record: its `_Topic` made, after the record is written."""
        topic, log_time_ns, message, data = record
        channel = self._channel(topic, message)
        link = chain.TopicLink(topic)
        seq = self._chain.add_on(link, log_time_ns, data)
        assert self._mcap is not None
        self._mcap.add_message(channel, log_time_ns, data, seq)
        self.records_written += 1
        observe = self.snapshot.observer(topic, message)
        self._topics[topic] = _Topic(link, message, observe, log_time_ns, channel, self._seq)
        if observe is not None:
            observe((topic, log_time_ns, message, data, self._seq, seq))

    def checkpoint(self, now_ns: int, dropped: int, final: bool = False) -> None:
        count, head = self._chain.count, self._chain.head
        m: Any = schemas.CheckpointMsg(
            record_count=count,
            chain_sha256=head,
            final=final,
            dropped_total=dropped,
            file_seq=self._seq,
            stamp_ns=now_ns,
        )
        if self.key is not None:
            m.key_id = self.config.key_id()
            m.hmac_sha256 = chain.checkpoint_mac(self.key, count, head, final)
        elif self.signer is not None:
            fp = self.signer.fingerprint
            m.key_id = m.signer_fingerprint = fp
            m.signer_public_key = self.signer.public_raw
            m.ed25519_signature = self.signer.sign(
                signed_message(count, final, dropped, self._seq, head)
            )
        self.write((CHECKPOINT_TOPIC, now_ns, "Checkpoint", m.SerializeToString()))

    def flush(self, now_ns: int, dropped: int) -> None:
        """Checkpoint, close the chunk in progress and hand it to the OS (fsync if asked):
        everything written so far survives a SIGKILL and verifies up to this checkpoint."""
        if self._mcap is None or self._stream is None:
            return
        self.checkpoint(now_ns, dropped)
        self._mcap.flush()
        if self.config.fsync:
            os.fsync(self._stream.fileno())
