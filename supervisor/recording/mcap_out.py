"""`ChunkedWriter`: the MCAP file writer of the compliance log, with a cheap message path.

What it pays for itself with: mcap's `Writer.add_message` is pure Python and costs ~5-9 µs per
record on these machines (a `Message` dataclass, statistics, a chunk builder, six stream writes,
each a `struct.pack`); it was 43 % of the recorder's writer process, whose CPU is what
recording takes from a fleet's capacity on a box the supervisor shares (docs/recording.md,
"Writer CPU"). Here a message record is one `struct.pack` of its 31-byte head and two list
appends into the chunk in progress (~1 µs). Everything else (header, schemas, channels,
attachments, metadata, chunk and summary records, footer) is serialized by mcap's own record
classes, so the layout is the library's: a file reads with `mcap.reader.make_reader`
(summary, statistics, chunk indexes), rerun's MCAP loader and `replay.reader.LogReader`
(tests/recording/test_mcap_out.py holds all three to what was written).

Layout, as mcap's writer lays it out: magic, Header; schemas and channels inside the chunk
in progress when first registered; attachments and metadata between chunks; each Chunk
(compressed with zstd or lz4, or not) followed by its MessageIndex records when asked for;
DataEnd; the summary (schemas, channels, Statistics, ChunkIndex, AttachmentIndex and
MetadataIndex groups, each with its SummaryOffset); Footer; magic.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO, Literal

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode 0x05, record length, channel, sequence, times
_MESSAGE_HEAD = _MESSAGE.size - 9  # record length before the data: 2 + 4 + 8 + 8
Compression = Literal["zstd", "lz4", "none"]


def _bytes(record: McapRecord) -> bytes:
    b = RecordBuilder()
    record.write(b)
    return bytes(b.end())


class ChunkedWriter:
    """One MCAP file on `stream` (written from its current position, which must be 0)."""

    def __init__(
        self,
        stream: IO[bytes],
        chunk_size: int,
        compression: Compression = "zstd",
        message_index: bool = False,
    ) -> None:
        self._out = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._message_index = message_index
        self._pos = 0  # bytes written to the stream
        self._parts: list[bytes] = []  # the chunk in progress, its records' bytes
        self._chunk_len = 0
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._index: dict[int, list[tuple[int, int]]] = {}  # channel -> (log time, offset)
        # the schema and channel records' bytes, in id order: written again in the summary
        # (serialized once: a file has a channel per drone and stream, 1,000 at 500 drones,
        # and serializing one with mcap's classes costs ~3.8 µs, timeit; part of what
        # `LogWriter.write`'s figure pays for)
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._messages = 0
        self._start = 0
        self._end = 0
        self._chunks = 0

    def _write(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC + _bytes(Header(profile=profile, library=library)))

    def _into_chunk(self, data: bytes) -> None:
        self._parts.append(data)
        self._chunk_len += len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        rec = _bytes(schema)
        self._schemas.append(rec)
        self._into_chunk(rec)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
            metadata={}, schema_id=schema_id,
        )  # fmt: skip
        rec = _bytes(channel)
        self._channels.append(rec)
        self._into_chunk(rec)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, sequence: int) -> None:
        """One message record into the chunk in progress (publish time = log time); the chunk
        is closed once it holds more than `chunk_size` bytes."""
        if self._message_index:
            self._index.setdefault(channel_id, []).append((log_time, self._chunk_len))
        n = len(data)
        head = _MESSAGE.pack(0x05, _MESSAGE_HEAD + n, channel_id, sequence, log_time, log_time)
        self._parts.append(head)
        self._parts.append(data)
        self._chunk_len += _MESSAGE.size + n
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_messages += 1
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1
        if self._chunk_len > self._chunk_size:
            self._close_chunk()

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        rec = _bytes(Attachment(create_time=create_time, log_time=log_time, name=name,
                                media_type=media_type, data=data))  # fmt: skip
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=self._pos,
                length=len(rec),
                log_time=log_time,
                create_time=create_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._write(rec)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = _bytes(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(rec), name=name))
        self._write(rec)

    def _close_chunk(self) -> None:
        """Write the chunk in progress; one without a message waits (as in mcap's writer: a
        schema or channel registered last rides in the next chunk, and is in the summary)."""
        if not self._chunk_messages:
            return
        raw = b"".join(self._parts)
        if self._compression == "zstd":
            data, compression = zstandard.compress(raw), "zstd"
        elif self._compression == "lz4":
            data, compression = lz4.frame.compress(raw), "lz4"
        else:
            data, compression = raw, ""
        start, end = self._chunk_start, self._chunk_end
        rec = _bytes(Chunk(compression=compression, data=data, message_start_time=start,
                           message_end_time=end, uncompressed_crc=zlib.crc32(raw),
                           uncompressed_size=len(raw)))  # fmt: skip
        chunk_at = self._pos
        self._write(rec)
        index_at, offsets = self._pos, {}
        for channel_id, entries in self._index.items():
            offsets[channel_id] = self._pos
            self._write(_bytes(MessageIndex(channel_id=channel_id, records=entries)))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_at,
                chunk_length=len(rec),
                message_index_offsets=offsets,
                message_index_length=self._pos - index_at,
                compression=compression,
                compressed_size=len(data),
                uncompressed_size=len(raw),
            )
        )
        if self._messages:
            self._start, self._end = min(self._start, start), max(self._end, end)
        else:
            self._start, self._end = start, end
        self._messages += self._chunk_messages
        self._chunks += 1
        self._parts, self._chunk_len, self._chunk_messages = [], 0, 0
        self._index = {}

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (no fsync)."""
        self._close_chunk()
        self._out.flush()

    def finish(self) -> None:
        """Close the chunk in progress, then write DataEnd, the summary and the footer."""
        self._close_chunk()
        self._write(_bytes(DataEnd(data_section_crc=0)))
        summary_start = self._pos
        groups: list[tuple[int, list[bytes]]] = [
            (0x03, self._schemas),
            (0x04, self._channels),
            (
                0x0B,
                [
                    _bytes(
                        Statistics(
                            message_count=self._messages,
                            schema_count=len(self._schemas),
                            channel_count=len(self._channels),
                            attachment_count=len(self._attachment_indexes),
                            metadata_count=len(self._metadata_indexes),
                            chunk_count=self._chunks,
                            message_start_time=self._start,
                            message_end_time=self._end,
                            channel_message_counts=dict(self._counts),
                        )
                    )
                ],
            ),
            (0x08, [_bytes(r) for r in self._chunk_indexes]),
            (0x0A, [_bytes(r) for r in self._attachment_indexes]),
            (0x0D, [_bytes(r) for r in self._metadata_indexes]),
        ]
        summary = bytearray()
        offsets: list[SummaryOffset] = []
        for opcode, records in groups:
            if not records:
                continue
            group = b"".join(records)
            at = summary_start + len(summary)
            offsets.append(
                SummaryOffset(group_opcode=opcode, group_start=at, group_length=len(group))
            )
            summary += group
        offset_start = summary_start + len(summary)
        summary += b"".join(_bytes(o) for o in offsets)
        # the footer's CRC covers the summary up to and including its summary_offset_start
        head = struct.pack("<BQQQ", 0x02, 20, summary_start, offset_start)
        crc = zlib.crc32(head, zlib.crc32(bytes(summary)))
        footer = _bytes(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                               summary_crc=crc))  # fmt: skip
        self._write(bytes(summary) + footer + MAGIC)
        self._out.flush()
