"""Rewrite a log with one record edited, deleted or moved: what a forger would do naively."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

# (index, topic, data) -> new data, or None to drop the record
Edit = Callable[[int, str, bytes], bytes | None]


def rewrite(
    src: Path,
    dst: Path,
    edit: Edit,
    swap: tuple[int, int] | None = None,
    attachment: Callable[[str, bytes], bytes] | None = None,
    duplicate: int | None = None,
) -> None:
    """`duplicate`: write that record twice (same sequence number), as a replayed copy."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        records = list(reader.iter_messages(log_time_order=False))
        attachments = list(reader.iter_attachments())
        metadata = list(reader.iter_metadata())
    if swap is not None:
        a, b = swap
        records[a], records[b] = records[b], records[a]
    if duplicate is not None:
        records.insert(duplicate + 1, records[duplicate])
    with open(dst, "wb") as out:
        w = Writer(out, chunk_size=64 * 1024)
        w.start(profile="fleetsafe", library="tamper")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for att in attachments:
            data = att.data if attachment is None else attachment(att.name, att.data)
            w.add_attachment(att.create_time, att.log_time, att.name, att.media_type, data)
        for md in metadata:
            w.add_metadata(md.name, dict(md.metadata))
        for i, (schema, channel, msg) in enumerate(records):
            assert schema is not None
            if schema.id not in schema_ids:
                schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id]
                )
            data = edit(i, channel.topic, msg.data)
            if data is None:
                continue
            w.add_message(
                channel_ids[channel.id], msg.log_time, data, msg.publish_time, sequence=msg.sequence
            )
        w.finish()


def topic_index(src: Path, topic: str, nth: int = 0) -> int:
    """The file-order index of the nth record on a topic."""
    with open(src, "rb") as f:
        seen = 0
        for i, (_s, ch, _m) in enumerate(make_reader(f).iter_messages(log_time_order=False)):
            if ch.topic == topic:
                if seen == nth:
                    return i
                seen += 1
    raise LookupError(topic)
