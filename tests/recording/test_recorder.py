"""The recorder: never blocks, counts what it drops, rotates with sortable names, signs
checkpoints, and its logs read back with mcap's own reader and protobuf schema decoding."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from replay.audit.run import AuditOptions, audit_logs
from replay.reader import LogReader
from replay.scenario import ScenarioSpec, SyntheticFleet, record_scenario
from supervisor.core.clock import ManualClock
from supervisor.recording import schemas
from supervisor.recording.config import RecorderConfig, write_key_file
from supervisor.recording.recorder import Recorder
from supervisor.stops.latch import FLEET, Scope
from supervisor.stops.record import STOP_TOPIC, StopRecord
from tests.recording.slow_writer import slow_writer
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000


def _drive(rec: Recorder, fleet: SyntheticFleet, clock: ManualClock, ticks: int) -> None:
    for k in range(ticks):
        clock.set(START_NS + k * PERIOD_NS)
        fleet.step(rec, clock.now_ns())


def _full(tmp_path: Path, monkeypatch) -> tuple[Recorder, ManualClock, Callable[[], None]]:
    """A recorder with a 16-record queue fed 100 ticks of two drones faster than its writer
    (slowed to 2 ms a record) writes; and what puts the writer's speed back."""
    restore = slow_writer(monkeypatch)
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path, queue_max_records=16, flush_interval_s=0.1)
    rec = Recorder(cfg, fleet.session_info(), clock=clock)
    _drive(rec, fleet, clock, 100)
    return rec, clock, restore


def test_full_queue_drops_counts_and_never_blocks(tmp_path: Path, monkeypatch) -> None:
    rec, _, restore = _full(tmp_path, monkeypatch)
    stats = rec.stats()
    health = rec.health()
    restore()
    rec.close()
    # Records were dropped while the producer ran on: a blocking put would have waited for the
    # slow writer instead and dropped nothing (no wall-clock assertion needed).
    assert stats.dropped > 0
    assert health["kind"] == "mcap" and health["dropped"] == stats.dropped
    result = audit_logs(list(rec.stats().files))
    dropped = result.report["hash_chain"]["files"][0]["dropped_by_recorder"]
    assert dropped == rec.stats().dropped
    assert any("dropped by the recorder" in r for r in result.reasons)


def test_a_full_queue_still_takes_an_operators_stop_and_release(
    tmp_path: Path, monkeypatch
) -> None:
    """Records past `queue_max_records` are dropped, but not a stop or a release: the audit
    judges the fleet against each stop from its record. A refused stop message (anyone can
    send one) is dropped like any other record."""
    rec, clock, restore = _full(tmp_path, monkeypatch)
    assert rec.stats().queue_depth >= 16  # full
    stop = StopRecord("stop", "s-1", Scope(FLEET), "hold", "alice", "test", START_NS)
    release = StopRecord("release", "", Scope(FLEET), "", "alice", "", START_NS + 1, ("s-1",))
    refused = StopRecord("refused", "", None, "", "mallory", "", 0, refusal="bad_mac")
    dropped = rec.stats().dropped
    for event in (stop, refused, release):
        rec.on_input("stop", STOP_TOPIC, clock.now_ns(), event)
    assert rec.stats().dropped == dropped + 1  # the refusal only
    restore()
    rec.close()
    events = []
    for path in rec.stats().files:
        with open(path, "rb") as f:
            for m in LogReader(f).messages():
                if m.topic == STOP_TOPIC:
                    events.append(schemas.StopEventMsg.FromString(m.data))
    assert [(e.event, e.stop_id) for e in events] == [("stop", "s-1"), ("release", "")]


def test_rotation_names_sort_and_the_chain_links_files(tmp_path: Path) -> None:
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path, rotate_max_duration_s=1.0, flush_interval_s=10.0)
    rec = Recorder(cfg, fleet.session_info(), clock=clock)
    for k in range(175):
        clock.set(START_NS + k * PERIOD_NS)
        fleet.step(rec, clock.now_ns())
        if k % 25 == 24:
            rec.flush()
    rec.close()
    files = list(rec.stats().files)
    assert len(files) >= 3
    assert files == sorted(files) == sorted(tmp_path.glob("*.mcap"))
    assert all(f.name.startswith("fleetsafe-20251213T") for f in files)
    result = audit_logs(files)
    assert result.report["hash_chain"]["ok"], result.report["hash_chain"]
    assert result.report["command_compliance"]["recomputed_different"] == 0
    assert result.report["command_compliance"]["decisions"] == 175 * 3
    # a file moved between two others breaks the link
    swapped = [files[0], files[2], files[1], *files[3:]]
    assert not audit_logs(swapped).report["hash_chain"]["ok"]


def test_signed_checkpoints_verify_only_with_the_key(tmp_path: Path) -> None:
    key_file = tmp_path / "recorder.key"
    write_key_file(key_file, bytes(range(32)))
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=1, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path / "logs", signing_key_file=key_file)
    rec = Recorder(cfg, fleet.session_info(), clock=clock)
    _drive(rec, fleet, clock, 60)
    rec.close()
    files = list(rec.stats().files)
    good = audit_logs(files, AuditOptions(key=bytes(range(32)))).report["hash_chain"]
    assert good["ok"] and good["files"][0]["signatures_verified"] >= 2
    bad = audit_logs(files, AuditOptions(key=bytes(32))).report["hash_chain"]
    assert not bad["ok"]
    assert any("HMAC" in p for p in bad["files"][0]["signature_problems"])
    assert bad["files"][0]["broken_at_record"] is None  # a wrong key is not an edit


def test_mcap_reader_decodes_every_record_with_the_logged_schemas(small_log: Path) -> None:
    topics: dict[str, int] = {}
    with open(small_log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _msg, decoded in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "protobuf"
            assert decoded.DESCRIPTOR.full_name == schema.name
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/drone/d01/decision":
                speed = (
                    sum(
                        c * c
                        for c in (
                            decoded.limited_velocity_mps.x,
                            decoded.limited_velocity_mps.y,
                            decoded.limited_velocity_mps.z,
                        )
                    )
                    ** 0.5
                )
                assert speed <= decoded.cap_mps and decoded.binding
        names = {a.name for a in reader.iter_attachments()}
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert topics["/drone/d00/decision"] == topics["/drone/d01/decision"] == 150
    assert "/fleetsafe/decisions" not in topics
    assert topics["/drone/d00/pose"] == 150 and topics["/detections/cam"] == 30
    assert names == {
        "airframe/cognifly-carbon.toml",
        "body_regions/body_regions.toml",
        "policy/warehouse-altitude.toml",
    }
    session = meta["fleetsafe.session"]
    for name in names:
        assert len(session[f"sha256:{name}"]) == 64


def _log_with(tmp_path: Path, message_index: bool) -> Path:
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path, message_index=message_index, flush_interval_s=10.0)
    rec = Recorder(cfg, fleet.session_info(), clock=clock)
    _drive(rec, fleet, clock, 60)
    rec.close()
    (path,) = rec.stats().files
    return path


def test_message_indexes_are_optional_and_readers_filter_topics_either_way(
    tmp_path: Path,
) -> None:
    """By default the log has no MCAP message index records (they doubled the writer's cost per
    message, issue 20); `message_index = true` writes them. mcap's own reader filters a topic
    the same either way, and the audit passes either way."""
    files = {flag: _log_with(tmp_path / str(flag), flag) for flag in (False, True)}
    seen: dict[bool, list[tuple[int, bytes]]] = {}
    for flag, path in files.items():
        with open(path, "rb") as f:
            reader = make_reader(f)
            offsets = [c.message_index_offsets for c in reader.get_summary().chunk_indexes]
            assert offsets and all(bool(o) == flag for o in offsets)
            poses = reader.iter_messages(topics=["/drone/d01/pose"])
            seen[flag] = [(m.log_time, m.data) for _s, _c, m in poses]
        assert audit_logs([path]).verdict == "PASS"
    assert len(seen[False]) == 60 and seen[False] == seen[True]


def test_mcap_reader_decodes_a_per_batch_log_with_its_schemas(tmp_path: Path) -> None:
    """The service's default: one `Decisions` record of columns per batch, decoded by a reader
    without fleetsafe, every row's output within its cap."""
    log = record_scenario(
        tmp_path, ScenarioSpec(n_drones=2), 3.0, START_NS, decision_records="per_batch"
    )
    topics: dict[str, int] = {}
    rows: dict[str, int] = {}
    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _msg, decoded in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "protobuf"
            assert decoded.DESCRIPTOR.full_name == schema.name
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/fleetsafe/decisions":
                assert schema.name == "fleetsafe.log.Decisions"
                assert list(decoded.row) == [0, 1] and list(decoded.fleet_row) == [0, 1]
                for k, drone in enumerate(decoded.drone_id):
                    rows[drone] = rows.get(drone, 0) + 1
                    v = decoded.limited_velocity_mps[3 * k : 3 * k + 3]
                    assert sum(c * c for c in v) ** 0.5 <= decoded.cap_mps[k]
                    assert decoded.binding[k] and decoded.reason[k]
    assert topics["/fleetsafe/decisions"] == 150 and rows == {"d00": 150, "d01": 150}
    assert not any(t.endswith("/decision") for t in topics)
    assert topics["/drone/d00/pose"] == 150 and topics["/detections/cam"] == 30


def _commands_logged(files: tuple[Path, ...]) -> list[int]:
    """The recv_ns of every command logged in `files`, in file order: a `VelocityCommand`
    record each, or runs of them in `Commands` records (the default)."""
    from replay.reader import LogReader
    from supervisor.recording.schemas import CommandsMsg, VelocityCommandMsg

    out = []
    for path in files:
        with open(path, "rb") as f:
            for m in LogReader(f).messages():
                if m.schema.endswith(".VelocityCommand"):
                    out.append(VelocityCommandMsg.FromString(m.data).recv_ns)
                elif m.schema.endswith(".Commands"):
                    out.extend(CommandsMsg.FromString(m.data).recv_ns)
    return out


def test_a_value_the_log_cannot_hold_is_counted_as_dropped_and_the_rest_is_written(
    tmp_path: Path,
) -> None:
    """The decision thread packs each item as it queues it: a value no record holds is a loss
    the checkpoints count, never an exception in the service's loop."""
    from supervisor.core.inputs import VelocityCommand

    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    rec = Recorder(RecorderConfig(directory=tmp_path), fleet.session_info())
    key = "fleetsafe/drone/d0/cmd_vel"
    rec.on_input("cmd_vel", key, START_NS, VelocityCommand("d0", START_NS, (0.1, 0.0, 0.0)))
    rec.on_input("cmd_vel", key, START_NS + 1, object())  # type: ignore[arg-type]
    rec.on_input("cmd_vel", key, START_NS + 2, VelocityCommand("d0", START_NS, (0.2, 0.0, 0.0)))
    rec.close()
    assert rec.stats().dropped == 1
    assert _commands_logged(rec.stats().files) == [START_NS, START_NS + 2]


def test_flushes_from_another_thread_keep_a_stream_whole_and_in_order(tmp_path: Path) -> None:
    """The sender drains the queue without a Python step per item and walks it item by item
    only while a flush or stop marker is queued: flushes asked from another thread in the
    middle of a stream each come back, and every input is written once, in order."""
    import threading

    from supervisor.core.inputs import VelocityCommand

    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    cfg = RecorderConfig(directory=tmp_path, queue_max_records=1_000_000)
    rec = Recorder(cfg, fleet.session_info())
    key, n = "fleetsafe/drone/d0/cmd_vel", 30_000
    flushed: list[bool] = []

    def flusher() -> None:
        for _ in range(20):
            flushed.append(rec.flush(timeout_s=10.0))
            if not flushed[-1]:
                return

    t = threading.Thread(target=flusher)
    t.start()
    for k in range(n):
        rec.on_input("cmd_vel", key, START_NS + k, VelocityCommand("d0", START_NS, (0.0, 0.0, 0.0)))
    t.join()
    closing = threading.Thread(target=rec.close, daemon=True)  # a lost stop marker: no hang
    closing.start()
    closing.join(30.0)
    assert not closing.is_alive(), "the recorder did not close"
    assert flushed == [True] * 20
    assert rec.stats().dropped == 0
    assert _commands_logged(rec.stats().files) == [START_NS + k for k in range(n)]
