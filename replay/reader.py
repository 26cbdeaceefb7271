"""A truncation-tolerant reader of MCAP logs: every complete record before a damaged tail.

mcap's `make_reader` seeks to the summary at the end of the file and fails on a file whose
writer was killed. This reader walks the file forwards with mcap's non-seeking
`StreamReader` (chunks emitted whole) and unpacks chunks itself, so a torn last chunk costs
only that chunk, and `ReadReport` says how much was recovered. Readers take `IO[bytes]`.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from typing import IO

from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Metadata, Schema
from mcap.stream_reader import StreamReader

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05


@dataclass(frozen=True, slots=True)
class LogMessage:
    topic: str
    schema: str  # the schema's full name, e.g. fleetsafe.log.Pose
    log_time_ns: int
    sequence: int
    data: bytes


@dataclass
class ReadReport:
    size_bytes: int = 0
    parsed_bytes: int = 0  # end of the last complete top-level record
    messages: int = 0
    chunks: int = 0
    complete: bool = False  # the footer was reached: the writer closed the file
    error: str | None = None  # why reading stopped early
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None

    @property
    def lost_bytes(self) -> int:
        return max(0, self.size_bytes - self.parsed_bytes)

    def summary(self) -> str:
        state = "complete" if self.complete else f"TRUNCATED ({self.error or 'no footer'})"
        return (
            f"{state}: {self.messages} messages in {self.chunks} chunks recovered, "
            f"{self.parsed_bytes}/{self.size_bytes} bytes ({self.lost_bytes} unreadable)"
        )


@dataclass
class LogReader:
    """Iterate `messages()` once; attachments and metadata fill in as they are met."""

    stream: IO[bytes]
    size_bytes: int | None = None
    attachments: dict[str, Attachment] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    report: ReadReport = field(default_factory=ReadReport)

    def __post_init__(self) -> None:
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, tuple[str, str]] = {}
        self.schema_data: dict[str, bytes] = {}
        if self.size_bytes is None:
            pos = self.stream.tell()
            self.size_bytes = self.stream.seek(0, 2)
            self.stream.seek(pos)
        self.report.size_bytes = self.size_bytes

    def _schema(self, s: Schema) -> None:
        self._schemas[s.id] = s
        self.schema_data[s.name] = s.data

    def _channel(self, c: Channel) -> None:
        s = self._schemas.get(c.schema_id)
        self._channels[c.id] = (c.topic, s.name if s else "")

    def _unpack(self, chunk: Chunk) -> list[LogMessage]:
        if chunk.compression == "zstd":
            import zstandard

            raw = zstandard.ZstdDecompressor().decompress(
                chunk.data, max_output_size=chunk.uncompressed_size
            )
        elif chunk.compression == "lz4":
            import lz4.frame

            raw = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            raw = chunk.data
        else:
            raise ValueError(f"unknown chunk compression {chunk.compression!r}")
        if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        out: list[LogMessage] = []
        view = memoryview(raw)
        pos, end = 0, len(raw)
        channels = self._channels
        while pos + 9 <= end:
            op, length = _REC.unpack_from(view, pos)
            body = pos + 9
            pos = body + length
            if pos > end:
                raise ValueError("record overruns its chunk")
            if op == _OP_MESSAGE:
                ch, seq, log_time, _pub = _MSG.unpack_from(view, body)
                topic, schema = channels[ch]
                out.append(LogMessage(topic, schema, log_time, seq, bytes(view[body + 22 : pos])))
            elif op == _OP_CHANNEL:
                self._channel(Channel.read(ReadDataStream(BytesIO(view[body:pos]))))
            elif op == _OP_SCHEMA:
                self._schema(Schema.read(ReadDataStream(BytesIO(view[body:pos]))))
        return out

    def messages(self) -> Iterator[LogMessage]:
        rep = self.report
        data_ended = False
        footer = False
        try:
            for rec in StreamReader(self.stream, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    if data_ended:
                        continue
                    msgs = self._unpack(rec)
                    rep.parsed_bytes = self.stream.tell()
                    rep.chunks += 1
                    if msgs:
                        rep.messages += len(msgs)
                        if rep.first_log_time_ns is None:
                            rep.first_log_time_ns = msgs[0].log_time_ns
                        rep.last_log_time_ns = max(rep.last_log_time_ns or 0, msgs[-1].log_time_ns)
                    yield from msgs
                    continue
                rep.parsed_bytes = self.stream.tell()
                if isinstance(rec, Schema) and not data_ended:
                    self._schema(rec)
                elif isinstance(rec, Channel) and not data_ended:
                    self._channel(rec)
                elif isinstance(rec, Attachment):
                    self.attachments[rec.name] = rec
                elif isinstance(rec, Metadata):
                    self.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, DataEnd):
                    data_ended = True
                elif isinstance(rec, Footer):
                    footer = True
            # the closing magic after the footer was read too: the writer finished the file
            rep.complete = footer
            if rep.complete:
                rep.parsed_bytes = rep.size_bytes
        except Exception as exc:  # a torn tail: keep what was read
            rep.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
