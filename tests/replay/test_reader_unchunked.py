"""A log rewritten without chunks (valid MCAP, e.g. by another tool) reads as its chunked
original does, and a cut one keeps every message before the cut."""

from __future__ import annotations

import io
import json
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from replay.audit.run import AuditOptions, audit_logs
from replay.reader import LogReader
from tests.replay.conftest import SCENARIO


def _unchunked(src: Path) -> bytes:
    out = io.BytesIO()
    with open(src, "rb") as f:
        reader = make_reader(f)
        w = Writer(out, use_chunking=False)
        w.start(profile="fleetsafe", library="test")
        for att in reader.iter_attachments():
            w.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, ch, m in reader.iter_messages(log_time_order=False):
            assert schema is not None
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if ch.id not in channels:
                enc, sid = ch.message_encoding, schemas[schema.id]
                channels[ch.id] = w.register_channel(ch.topic, enc, sid)
            w.add_message(channels[ch.id], m.log_time, m.data, m.publish_time, sequence=m.sequence)
        w.finish()
    return out.getvalue()


def _messages(data: bytes) -> tuple[list[tuple[object, ...]], LogReader]:
    reader = LogReader(io.BytesIO(data))
    return [tuple(m) for m in reader.messages()], reader


def test_an_unchunked_log_reads_and_audits_as_its_chunked_original(tmp_path: Path) -> None:
    flat = _unchunked(SCENARIO)
    got, reader = _messages(flat)
    want, _ = _messages(SCENARIO.read_bytes())
    assert got == want and len(got) > 1000
    assert reader.report.complete and reader.report.chunks == 0
    (tmp_path / "flat.mcap").write_bytes(flat)
    a = audit_logs([tmp_path / "flat.mcap"]).report
    two = audit_logs([tmp_path / "flat.mcap"], AuditOptions(chain_process=True)).report
    assert json.dumps(two, default=repr) == json.dumps(a, default=repr)
    b = audit_logs([SCENARIO]).report
    assert a["command_compliance"] == b["command_compliance"]
    assert a["stale_inputs"] == b["stale_inputs"] and a["hash_chain"]["ok"]


def test_a_cut_unchunked_log_keeps_every_message_before_the_cut() -> None:
    flat = _unchunked(SCENARIO)
    cut = flat[: len(flat) * 3 // 5]
    got, reader = _messages(cut)
    want, _ = _messages(flat)
    assert not reader.report.complete and reader.report.error
    assert 0 < len(got) < len(want) and got == want[: len(got)]
    assert reader.report.lost_bytes < 300  # at most the record the cut went through
