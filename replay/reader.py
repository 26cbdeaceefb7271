"""A truncation-tolerant reader of MCAP logs: every complete record before a damaged tail.

mcap's `make_reader` seeks to the summary at the end of the file and fails on a file whose
writer was killed (mcap's non-seeking `StreamReader` gets as far as the tear, but raises
there and does not say where). This reader reads the stream once and walks the top-level
records forwards in memory (an audit's files are read whole anyway; record by record from the
stream cost a read call per message index, one per channel per chunk): a
record is used only once all its bytes are there, chunks are unpacked here, messages outside
chunks (a file written without them) are read as well, message indexes are skipped, and
`ReadReport` says how many bytes and messages were recovered. Rare records
(schema, channel, attachment, metadata) are parsed with mcap's record classes. Readers take
`IO[bytes]`.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from typing import IO, Any, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Chunk, Metadata, Schema

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_MSG_REC = struct.Struct("<BQHIQQ")  # a message record: opcode, length, then _MSG
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
MAGIC = b"\x89MCAP0\r\n"
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_OP_MESSAGE_INDEX, _OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = 0x07, 0x09, 0x0C, 0x0F


class LogMessage(NamedTuple):
    """One message record (a tuple: made once per record, the cheapest immutable record)."""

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
    """Iterate `messages()` (or `chunks()`) once; attachments and metadata fill in as they
    are met."""

    stream: IO[bytes]
    size_bytes: int | None = None
    attachments: dict[str, Attachment] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    report: ReadReport = field(default_factory=ReadReport)

    def __post_init__(self) -> None:
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, tuple[str, str]] = {}
        self.schema_data: dict[str, bytes] = {}
        self.chunk_offset_bytes = 0  # where the chunk of the message last yielded starts
        self._zstd: Any = None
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
            if self._zstd is None:  # one per reader: a context costs ~25 us to make
                import zstandard

                self._zstd = zstandard.ZstdDecompressor()
            raw = self._zstd.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame

            raw = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            raw = chunk.data
        else:
            raise ValueError(f"unknown chunk compression {chunk.compression!r}")
        if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        return self._unpack_records(raw, 0, len(raw))

    def _unpack_records(self, raw: bytes, pos: int, end: int) -> list[LogMessage]:
        """The message records in raw[pos:end] (a chunk's records, or one top-level message);
        channel and schema records there are registered on the way."""
        out: list[LogMessage] = []
        append, new = out.append, tuple.__new__  # tuple.__new__: skips NamedTuple's __new__
        head, rec = _MSG_REC.unpack_from, _REC.unpack_from
        channels = self._channels
        while pos + 9 <= end:
            if pos + _MSG_REC.size <= end:  # a message record's header and fields at once
                op, length, ch, seq, log_time, _pub = head(raw, pos)
            else:
                (op, length), ch = rec(raw, pos), None
            body = pos + 9
            pos = body + length
            if pos > end:
                raise ValueError("record overruns its chunk")  # (or the file, unchunked)
            if op == _OP_MESSAGE:
                if length < _MSG.size or ch is None:
                    raise ValueError("message record shorter than its fields")
                topic, schema = channels[ch]
                append(new(LogMessage, (topic, schema, log_time, seq, raw[body + 22 : pos])))
            elif op == _OP_CHANNEL:
                self._channel(Channel.read(_stream(raw[body:pos])))
            elif op == _OP_SCHEMA:
                self._schema(Schema.read(_stream(raw[body:pos])))
        return out

    def messages(self) -> Iterator[LogMessage]:
        for msgs in self.chunks():
            yield from msgs

    def chunks(self) -> Iterator[list[LogMessage]]:
        """The messages a chunk at a time, in file order (`chunk_offset_bytes` is the chunk's
        start while its list is in hand)."""
        rep = self.report
        footer = False
        data_ended = False
        try:
            data = self.stream.read()  # one read: walking records in memory is the cheap part
            if data[:8] != MAGIC:
                raise ValueError("not an MCAP file (bad magic)")
            pos = rep.parsed_bytes = 8
            size = len(data)
            header = _REC.unpack_from
            while True:
                if pos + 9 > size:
                    raise EOFError(
                        f"record header cut at byte {pos}" if pos < size else "no footer"
                    )
                op, length = header(data, pos)
                start, body, pos = pos, pos + 9, pos + 9 + length
                if pos > size:
                    raise EOFError(f"record of {length} bytes cut at byte {start}")
                if op == _OP_MESSAGE_INDEX:  # one per channel per chunk: not needed forwards
                    rep.parsed_bytes = pos
                    continue
                if op in (_OP_CHUNK, _OP_MESSAGE) and not data_ended:
                    if op == _OP_CHUNK:
                        msgs = self._unpack(_chunk(data, body, pos))
                        rep.chunks += 1
                    else:  # a file written without chunks: each message a list of its own
                        msgs = self._unpack_records(data, start, pos)
                    self.chunk_offset_bytes = start
                    rep.parsed_bytes = pos
                    if msgs:
                        rep.messages += len(msgs)
                        if rep.first_log_time_ns is None:
                            rep.first_log_time_ns = msgs[0].log_time_ns
                        last = max(m[2] for m in msgs)  # log_time_ns
                        rep.last_log_time_ns = max(rep.last_log_time_ns or 0, last)
                    yield msgs
                    continue
                rep.parsed_bytes = pos
                if op == _OP_FOOTER:
                    if data[pos : pos + 8] != MAGIC:
                        raise EOFError("closing magic missing after the footer")
                    footer = True
                    break
                if op == _OP_DATA_END:
                    data_ended = True
                elif data_ended:
                    continue  # the summary repeats what the data section held
                elif op == _OP_SCHEMA:
                    self._schema(Schema.read(_stream(data[body:pos])))
                elif op == _OP_CHANNEL:
                    self._channel(Channel.read(_stream(data[body:pos])))
                elif op == _OP_ATTACHMENT:
                    att = Attachment.read(_stream(data[body:pos]))
                    self.attachments[att.name] = att
                elif op == _OP_METADATA:
                    md = Metadata.read(_stream(data[body:pos]))
                    self.metadata[md.name] = dict(md.metadata)
                # everything else: not needed to read forwards
        except Exception as exc:  # a torn tail: keep what was read
            rep.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        rep.complete = footer
        if footer:
            rep.parsed_bytes = rep.size_bytes


def _stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(body))


def _chunk(data: bytes, off: int, stop: int) -> Chunk:
    """The fields of the Chunk record in data[off:stop] (mcap's parser, minus a copy)."""
    if off + _CHUNK_HEAD.size > stop:
        raise ValueError("chunk record shorter than its header")
    start, end, size, crc, clen = _CHUNK_HEAD.unpack_from(data, off)
    off += _CHUNK_HEAD.size
    if off + clen + 8 > stop:
        raise ValueError("chunk record shorter than its header")
    compression = data[off : off + clen].decode()
    off += clen
    (rlen,) = struct.unpack_from("<Q", data, off)
    off += 8
    return Chunk(
        message_start_time=start,
        message_end_time=end,
        uncompressed_size=size,
        uncompressed_crc=crc,
        compression=compression,
        data=data[off : min(off + rlen, stop)],
    )
