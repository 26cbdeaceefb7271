"""The log's MCAP writer (`ChunkedWriter`), read back by three independent readers: mcap's
seeking reader (summary, statistics, chunk indexes, message indexes), its non-seeking stream
reader, and fleetsafe's truncation-tolerant `LogReader`."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import NonSeekingReader, make_reader

from replay.reader import LogReader
from supervisor.recording.mcap_out import ChunkedWriter


def _write(compression: str, message_index: bool, n: int = 3000) -> tuple[bytes, list]:
    rng = random.Random(7)
    out = io.BytesIO()
    w = ChunkedWriter(out, chunk_size=4096, compression=compression, message_index=message_index)  # type: ignore[arg-type]
    w.start("fleetsafe", "test")
    w.add_attachment(5, 6, "policy/a.toml", "application/toml", b"x = 1\n")
    w.add_metadata("fleetsafe.session", {"session_id": "s", "file_seq": "0"})
    schemas = {name: w.register_schema(f"pkg.{name}", "protobuf", b"descriptor") for name in "AB"}
    channels: dict[str, int] = {}
    written = []
    t = 1_000
    for seq in range(n):
        topic = f"/drone/d{rng.randrange(7)}/{rng.choice(['pose', 'cmd_vel'])}"
        if topic not in channels:
            channels[topic] = w.register_channel(
                topic, "protobuf", schemas["A" if "pose" in topic else "B"]
            )
        t += rng.randrange(0, 3_000_000)  # never backwards, sometimes equal
        data = rng.randbytes(rng.randrange(0, 300))
        w.add_message(channels[topic], t, data, seq)
        written.append((topic, t, seq, data))
        if seq == 1500:
            w.flush()  # a checkpoint's flush: the chunk closed early
            w.add_attachment(7, 8, "late.bin", "application/octet-stream", b"\x00\x01")
    w.finish()
    return out.getvalue(), written


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("message_index", [False, True])
def test_what_is_written_reads_back_with_every_reader(
    compression: str, message_index: bool
) -> None:
    data, written = _write(compression, message_index)
    r = make_reader(io.BytesIO(data))
    summary = r.get_summary()
    assert summary is not None and summary.statistics is not None
    st = summary.statistics
    assert st.message_count == len(written) and st.attachment_count == 2 and st.metadata_count == 1
    assert st.schema_count == 2 and st.channel_count == len(summary.channels)
    assert st.message_start_time == written[0][1] and st.message_end_time == written[-1][1]
    assert sum(st.channel_message_counts.values()) == len(written)
    assert st.chunk_count == len(summary.chunk_indexes) > 10
    got = [
        (c.topic, m.log_time, m.sequence, m.data)
        for _s, c, m in r.iter_messages(log_time_order=False)
    ]
    assert got == written
    by_time = [(m.log_time, m.sequence) for _s, _c, m in r.iter_messages()]
    assert by_time == sorted(by_time, key=lambda x: x[0]) and len(by_time) == len(written)
    pose = [(c.topic, m.sequence) for _s, c, m in r.iter_messages(topics=["/drone/d3/pose"])]
    assert pose == [(t, s) for t, _, s, _ in written if t == "/drone/d3/pose"]
    assert [a.name for a in r.iter_attachments()] == ["policy/a.toml", "late.bin"]
    assert [dict(m.metadata) for m in r.iter_metadata()] == [{"session_id": "s", "file_seq": "0"}]
    stream = [
        (c.topic, m.sequence) for _s, c, m in NonSeekingReader(io.BytesIO(data)).iter_messages()
    ]
    assert stream == [(t, s) for t, _, s, _ in written]
    ours = LogReader(io.BytesIO(data))
    assert [(m.topic, m.log_time_ns, m.sequence, m.data) for m in ours.messages()] == written
    assert ours.report.complete and ours.report.error is None
    assert list(ours.attachments) == ["policy/a.toml", "late.bin"]


def test_a_file_cut_anywhere_reads_up_to_its_last_complete_chunk() -> None:
    data, written = _write("zstd", False)
    counts = []
    for cut in range(200, len(data), len(data) // 23):
        r = LogReader(io.BytesIO(data[:cut]))
        msgs = [(m.topic, m.log_time_ns, m.sequence, m.data) for m in r.messages()]
        assert msgs == written[: len(msgs)] and not r.report.complete
        counts.append(len(msgs))
    assert counts == sorted(counts) and counts[0] == 0 and counts[-1] > len(written) // 2
