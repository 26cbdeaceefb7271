"""The audit's short ways through per-record work give what the long ways give."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from replay.audit.chain_check import ChainVerifier
from replay.audit.gaps import Gaps
from replay.decode import INPUT_DECODERS, SchemaDecoder
from replay.reader import LogMessage, LogReader
from supervisor.core.inputs import Pose, VelocityCommand
from supervisor.core.state import ROW_ARRAYS, FleetState
from tests.replay.conftest import SCENARIO


def test_decoded_inputs_equal_the_dataclass_built_values() -> None:
    decoder, seen = SchemaDecoder(), {"Pose": 0, "VelocityCommand": 0}
    with open(SCENARIO, "rb") as f:
        reader = LogReader(f)
        for msg in reader.messages():
            short = msg.schema.rsplit(".", 1)[-1]
            if short not in seen:
                continue
            m = decoder.decode(msg.schema, msg.data, reader.schema_data)
            _kind, _recv, got = INPUT_DECODERS[short](m)
            v = m.velocity_mps
            if short == "Pose":
                p, q = m.position_m, m.orientation_wxyz
                want: object = Pose(
                    m.drone_id, m.stamp_ns, (p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z)
                )
            else:
                want = VelocityCommand(m.drone_id, m.stamp_ns, (v.x, v.y, v.z), m.yaw_rate_rps)
            assert type(got) is type(want) and got == want and hash(got) == hash(want)
            seen[short] += 1
    assert min(seen.values()) > 100
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.stamp_ns = 0  # type: ignore[misc]


def test_fleet_copy_is_take_of_every_row_and_independent() -> None:
    rng = np.random.default_rng(5)
    fleet = FleetState([f"d{i}" for i in range(6)], [0, 1, 0, 1, 1, 0])
    for i, d in enumerate(fleet.ids):
        q = rng.normal(size=4)
        pos, vel = tuple(rng.normal(size=3)), tuple(rng.normal(size=3))
        fleet.apply_pose(Pose(d, 10 + i, pos, tuple(q / np.linalg.norm(q)), vel), 20 + i)  # type: ignore[arg-type]
    fleet.reject_command("d2", "velocity_mps: non-finite")
    copy, take = fleet.copy(), fleet.take(range(len(fleet)))
    assert copy.ids == take.ids and copy.index == take.index
    assert copy.invalid_reason == take.invalid_reason
    for name in ROW_ARRAYS:
        a, b = getattr(copy, name), getattr(take, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    before = copy.position_m.tobytes()
    fleet.apply_pose(Pose("d0", 99, (9.0, 9.0, 9.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), 99)
    fleet.reject_pose("d1", "stamp_ns: in the future")
    assert copy.position_m.tobytes() == before and copy.invalid_reason == take.invalid_reason


def test_gap_streams_report_what_feed_reports() -> None:
    rng = np.random.default_rng(11)
    limits = {"pose": 200, "cmd_vel": 300, "decision": 250}
    kinds = [*limits, "unknown"]
    by_feed, by_stream = Gaps(dict(limits)), Gaps(dict(limits))
    t = {(k, i): 0 for k in kinds for i in "abc"}
    for _ in range(3000):
        key = (kinds[int(rng.integers(4))], "abc"[int(rng.integers(3))])
        t[key] += int(rng.integers(1, 400))
        by_feed.feed(key[1], key[0], t[key])
        by_stream.stream(key[0])(key[1], t[key])
    assert by_stream.result() == by_feed.result() and by_feed.total_gaps > 100


def _msg(topic: str, schema: str, seq: int, data: bytes) -> LogMessage:
    return LogMessage(topic, f"fleetsafe.log.{schema}", 1000 + seq, seq, data)


def _records(head: bytes | None, topic: str, drop: int | None = None) -> list[LogMessage]:
    """A session, five poses and a checkpoint (its hash `head`; None: the true one)."""
    msgs = [_msg("/session", "Session", 0, b"session")]
    msgs += [_msg("/drone/d0/pose", "Pose", s, bytes([s]) * 9) for s in range(1, 6) if s != drop]
    if head is None:
        v = ChainVerifier()
        v.start_file("f.mcap")
        v.feed_chunk(msgs, _decode)
        head = v._head
    return [*msgs, _msg(topic, "Checkpoint", 6, head)]


def _decode(msg: LogMessage) -> object:
    """A session, or a checkpoint stating the hash its data holds."""
    if msg.schema.endswith("Session"):
        return SimpleNamespace(session_id="s", file_seq=0, prev_chain_sha256=b"")
    return SimpleNamespace(
        record_count=6, chain_sha256=msg.data, hmac_sha256=b"", final=True, dropped_total=0
    )


@pytest.mark.parametrize("shared_topic", [False, True])
@pytest.mark.parametrize("honest", [True, False])
@pytest.mark.parametrize("per_record", [True, False])
def test_a_checkpoint_is_checked_even_on_a_topic_that_carried_data(
    shared_topic: bool, honest: bool, per_record: bool
) -> None:
    topic = "/drone/d0/pose" if shared_topic else "/checkpoint"
    msgs = _records(None if honest else bytes(32), topic)
    v = ChainVerifier()
    v.start_file("f.mcap")
    if per_record:
        for m in msgs:
            v.feed(m, _decode(m))
    else:
        v.feed_chunk(msgs[:3], _decode)
        v.feed_chunk(msgs[3:], _decode)
    (f,) = v.verdict()["files"]
    assert f["checkpoints"] == 1 and f["records"] == 7
    assert v.ok is honest and bool(f["problems"]) is not honest


def test_a_missing_record_breaks_the_chain_in_chunks_too() -> None:
    msgs = _records(_records(None, "/checkpoint")[-1].data, "/checkpoint", drop=3)
    v = ChainVerifier()
    v.start_file("f.mcap")
    v.feed_chunk(msgs, _decode)
    (f,) = v.verdict()["files"]
    assert not v.ok and f["sequence_breaks"] > 0 and f["checkpoints"] == 1
