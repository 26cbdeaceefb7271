"""The per-batch input format: a `Commands` or `Poses` record spelled back is, value for value
and byte for byte, the `VelocityCommand` or `Pose` records the per-input format writes for the
same inputs; replay, the audit (one process or two), `fleetsafe play` and a rotated file
audited alone read the same from either format."""

from __future__ import annotations

import functools
import io
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest

import replay.audit.run as run
from replay.audit.run import AuditOptions, audit_logs
from replay.audit.tail_proc import TailJob
from replay.play import inputs as played_inputs
from replay.reader import LogReader
from replay.recompute import LogReplay, Visitor
from replay.scenario import ScenarioSpec, record_rotated, record_scenario
from supervisor.recording import encoding, input_columns, schemas
from supervisor.recording.config import InputRecords
from supervisor.recording.snapshot import StateSnapshot
from tests.recording.test_decision_columns import _without_files
from tests.replay.conftest import START_NS
from tests.replay.tamper import rewrite, topic_index

FORMATS: tuple[InputRecords, ...] = ("per_input", "per_batch")

ODD = [  # (key, recv_ns, drone_id, stamp_ns, velocity, yaw rate): what a record must hold
    ("fleetsafe/drone/d0/cmd_vel", 1, "d0", 0, (0.0, -0.0, 1e-300), 0),
    ("fleetsafe/drone/d1/cmd_vel", 2**62, "d1", -5, (math.nan, math.inf, -math.inf), -0.0),
    ("rt/d2/cmd_vel", 3, "drönë-2", 2**63 - 1, (1.5, 2, -3), 1e308),
    ("fleetsafe/drone/d0/cmd_vel", 4, "d0", 7, (np.float64(0.1), 0.2, 0.3), np.float64(-2.5)),
]


ODD_POSES = [  # (key, recv_ns, drone_id, stamp_ns, position, orientation, velocity)
    ("fleetsafe/drone/d0/pose", 1, "d0", 0, (0.0, -0.0, 1e-300), (1, 0, 0, 0), (0, 0, 0)),
    ("fleetsafe/drone/d1/pose", 2**62, "d1", -5, (math.nan, math.inf, -math.inf),
     (0.5, -0.5, 0.5, -0.5), (np.float64(0.1), 2, -3e3)),
    ("rt/d2/odom", 3, "drönë-2", 2**63 - 1, (1.5, 2, -3), (np.float32(0.7), 0.1, 0.2, 0.3),
     (True, 0.0, -0.0)),
]  # fmt: skip


def _commands(rows: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
    return [("C", *row) for row in rows]


def _poses(rows: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
    return [("P", *row) for row in rows]


def _bits(values: Any) -> bytes:
    return np.array(values, dtype=float).tobytes()  # NaN, -0.0 to the bit


def test_a_commands_record_is_its_command_records() -> None:
    items = _commands(ODD)
    topic, log_time_ns, schema, data = input_columns.encode_commands(items)
    assert (topic, log_time_ns, schema) == ("/fleetsafe/commands", 1, "Commands")
    m = schemas.CommandsMsg.FromString(data)
    keyed = encoding.KeyedRecords()
    for k, item in enumerate(items):
        assert input_columns.command_record(m, k) == keyed.command(item)
    decoded = input_columns.commands(m)
    for (kind, recv_ns, cmd), item in zip(decoded, items, strict=True):
        one = schemas.VelocityCommandMsg.FromString(keyed.command(item)[3])
        v = one.velocity_mps
        assert (kind, recv_ns) == ("cmd_vel", one.recv_ns)
        assert (cmd.drone_id, cmd.stamp_ns) == (one.drone_id, one.stamp_ns)
        want = (v.x, v.y, v.z, one.yaw_rate_rps)
        assert _bits((*cmd.velocity_mps, cmd.yaw_rate_rps)) == _bits(want)


def test_a_poses_record_is_its_pose_records() -> None:
    items = _poses(ODD_POSES)
    topic, log_time_ns, schema, data = input_columns.encode_poses(items)
    assert (topic, log_time_ns, schema) == ("/fleetsafe/poses", 1, "Poses")
    m = schemas.PosesMsg.FromString(data)
    keyed = encoding.KeyedRecords()
    for k, item in enumerate(items):
        assert input_columns.pose_record(m, k) == keyed.pose(item)
    for (kind, recv_ns, pose), item in zip(input_columns.poses(m), items, strict=True):
        one = schemas.PoseMsg.FromString(keyed.pose(item)[3])
        p, q, v = one.position_m, one.orientation_wxyz, one.velocity_mps
        assert (kind, recv_ns) == ("pose", one.recv_ns)
        assert (pose.drone_id, pose.stamp_ns) == (one.drone_id, one.stamp_ns)
        assert _bits((*pose.position_m, *pose.orientation_wxyz, *pose.velocity_mps)) == _bits(
            (p.x, p.y, p.z, q.w, q.x, q.y, q.z, v.x, v.y, v.z)
        )


def test_columns_that_disagree_are_refused() -> None:
    m = schemas.CommandsMsg.FromString(input_columns.encode_commands(_commands(ODD))[3])
    m.velocity_mps.append(1.0)
    with pytest.raises(input_columns.ColumnsError, match="velocity_mps"):
        input_columns.commands(m)
    p = schemas.PosesMsg.FromString(input_columns.encode_poses(_poses(ODD_POSES))[3])
    del p.orientation_wxyz[-1]
    with pytest.raises(input_columns.ColumnsError, match="orientation_wxyz"):
        input_columns.poses(p)
    with pytest.raises(input_columns.ColumnsError):  # a velocity of 2 values, at the writer
        input_columns.encode_commands([("C", "k", 1, "d0", 0, (0.0, 1.0), 0.0)])


def test_the_snapshot_keeps_a_batched_input_as_its_record() -> None:
    """The snapshot's entries for drones whose last pose and command came in `Poses` and
    `Commands` records are the records the per-input format would have written, each at its
    batch's place."""
    batch, single = StateSnapshot(), StateSnapshot()
    keyed = encoding.KeyedRecords()
    for seq, items, encode, one in (
        (40, _poses(ODD_POSES), input_columns.encode_poses, keyed.pose),
        (41, _commands(ODD), input_columns.encode_commands, keyed.command),
    ):
        batch.observe((*encode(items), 2, seq))
        for item in items:
            single.observe((*one(item), 2, seq))
    assert batch.entries() == single.entries()
    assert [e[0] for e in batch.entries()] == [
        "/drone/d0/pose", "/drone/d0/cmd_vel", "/drone/d1/pose", "/drone/d1/cmd_vel",
        "/drone/drönë-2/pose", "/drone/drönë-2/cmd_vel",
    ]  # fmt: skip


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same 12 s of the faulted 6-drone scenario (a refused command, a pose dropout, a
    silent detector), decisions per batch, poses and commands in each format."""
    spec = ScenarioSpec(n_drones=6, faults=True)
    out = tmp_path_factory.mktemp("commands")
    return {
        fmt: record_scenario(
            out / fmt, spec, 12.0, START_NS, decision_records="per_batch", input_records=fmt
        )
        for fmt in FORMATS
    }


def test_the_per_batch_log_holds_inputs_in_runs(two_logs: dict[str, Path]) -> None:
    counts: dict[str, Counter[str]] = {}
    for fmt, path in two_logs.items():
        with open(path, "rb") as f:
            counts[fmt] = Counter(m.schema.rsplit(".", 1)[-1] for m in LogReader(f).messages())
    batch, single = counts["per_batch"], counts["per_input"]
    # per-input records only where the recorder's sender cut a run at the end of a message,
    # leaving a piece shorter than RUN_MIN (a thread's timing: seen 0 and 2)
    singles = single["VelocityCommand"] + single["Pose"]
    assert batch["VelocityCommand"] + batch["Pose"] < singles / 10
    assert single["Commands"] == single["Poses"] == 0
    assert single["VelocityCommand"] > 12 * 50 * 5 and single["Pose"] > 12 * 50 * 5
    # a run each a tick (6 drones): its poses, then its commands
    assert 12 * 50 * 0.9 < batch["Commands"] <= 12 * 50 * 2
    assert 12 * 50 * 0.9 < batch["Poses"] <= 12 * 50 * 2


def test_a_small_fleets_runs_keep_their_per_input_records(tmp_path: Path) -> None:
    """Runs shorter than RUN_MIN are written one record per input (they cost less so), and the
    log audits as the per-input one does."""
    spec = ScenarioSpec(n_drones=input_columns.RUN_MIN - 1, faults=True)
    logs = {
        fmt: record_scenario(tmp_path / fmt, spec, 9.0, START_NS, input_records=fmt)
        for fmt in FORMATS
    }
    with open(logs["per_batch"], "rb") as f:
        names = Counter(m.schema.rsplit(".", 1)[-1] for m in LogReader(f).messages())
    assert names["Commands"] == names["Poses"] == 0 and names["VelocityCommand"] > 9 * 50
    reports = {fmt: audit_logs([p]).report for fmt, p in logs.items()}
    assert _without_files(reports["per_batch"]) == _without_files(reports["per_input"])


class _Inputs(Visitor):
    def __init__(self) -> None:
        self.inputs: list[str] = []

    def on_input(self, kind: str, recv_ns: int, value: Any, core: Any) -> None:
        self.inputs.append(f"{kind} {recv_ns} {value!r}")


def test_replay_applies_the_same_inputs_from_either_format(two_logs: dict[str, Path]) -> None:
    got = {}
    for fmt, path in two_logs.items():
        v = _Inputs()
        LogReplay([path], redecide=False).run(v)
        got[fmt] = v.inputs
    assert sum(s.startswith("cmd_vel ") for s in got["per_batch"]) > 12 * 50 * 5
    assert got["per_batch"] == got["per_input"]


def test_play_republishes_the_same_inputs_from_either_format(two_logs: dict[str, Path]) -> None:
    got = {fmt: [repr(x) for x in played_inputs([p])] for fmt, p in two_logs.items()}
    assert got["per_batch"] == got["per_input"] and len(got["per_batch"]) > 12 * 50 * 6


def test_the_audit_of_either_format_is_the_same(two_logs: dict[str, Path]) -> None:
    reports = {fmt: audit_logs([p]) for fmt, p in two_logs.items()}
    assert reports["per_batch"].verdict == reports["per_input"].verdict
    cc = reports["per_batch"].report["command_compliance"]
    assert cc["decisions"] == 12 * 50 * 6 and cc["recomputed_different"] == 0
    assert reports["per_batch"].report["stale_inputs"]["episodes"]
    assert _without_files(reports["per_batch"].report) == _without_files(
        reports["per_input"].report
    )


@pytest.mark.parametrize("fraction", [0.0, 0.27, 0.5, 0.93])
def test_the_two_process_audit_of_a_per_batch_log_is_the_one_process_audit(
    two_logs: dict[str, Path], monkeypatch: pytest.MonkeyPatch, fraction: float
) -> None:
    log = two_logs["per_batch"]
    monkeypatch.setattr(run, "_split_at_bytes", lambda paths: round(fraction * log.stat().st_size))
    with mock.patch.object(run, "TailJob", functools.partial(TailJob, fork=False)):
        two = audit_logs([log], AuditOptions(chain_process=True)).report
    one = audit_logs([log]).report
    assert json.dumps(two, default=repr) == json.dumps(one, default=repr)


def test_a_truncated_per_batch_log_audits_what_it_holds(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    data = two_logs["per_batch"].read_bytes()
    decided = []
    for cut in np.linspace(300, len(data) - 1, 7).astype(int):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        assert not LogReader(io.BytesIO(data[:cut])).report.complete
        cc = audit_logs([path]).report["command_compliance"]
        assert cc["recomputed_different"] == 0 and cc["violations"] == 0
        decided.append(cc["decisions"])
    assert decided == sorted(decided) and decided[-1] > 0


def test_every_rotated_file_with_batched_inputs_audits_alone(tmp_path: Path) -> None:
    """A rotated file's `Snapshot` carries each drone's last pose and command from the
    `Poses` and `Commands` records before it, so each file audits alone. The rotations land
    in the faults, and one between 8.0 s and 8.2 s, while d01's planner is quiet: that file
    decides d01 on the command before it, which only its snapshot holds (without it, 15 rows
    differ)."""
    spec = ScenarioSpec(n_drones=4, faults=True)  # runs of 3 or 4 inputs: some batched
    files = record_rotated(tmp_path, spec, 9.0, START_NS, 0.5, 5, input_records="per_batch")
    assert len(files) >= 6
    whole = audit_logs(files, AuditOptions(chain_process=False)).report
    assert whole["hash_chain"]["ok"]
    assert whole["command_compliance"]["decisions"] == 9 * 50 * 4
    decided = 0
    for f in files:
        r = audit_logs([f], AuditOptions(chain_process=False)).report
        c = r["command_compliance"]
        assert c["violations"] == 0 and c["recomputed_different"] == 0, (f.name, c)
        assert r["verdict"] != "FAIL", (f.name, r["reasons"])
        decided += c["decisions"]
    assert decided == 9 * 50 * 4


def test_an_edited_command_in_a_run_fails_the_audit(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    src = two_logs["per_batch"]
    target = topic_index(src, input_columns.COMMANDS_TOPIC, 200)

    def edit(i: int, topic: str, data: bytes) -> bytes:
        if i != target:
            return data
        m = schemas.CommandsMsg.FromString(data)
        m.velocity_mps[4] += 0.5
        return m.SerializeToString()

    out = tmp_path / "edited.mcap"
    rewrite(src, out, edit)
    result = audit_logs([out])
    assert result.verdict == "FAIL" and not result.report["hash_chain"]["ok"]


def test_a_commands_record_that_does_not_decode_is_counted(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    src = two_logs["per_batch"]
    target = topic_index(src, input_columns.COMMANDS_TOPIC, 100)
    garbled = schemas.CommandsMsg.FromString(input_columns.encode_commands(_commands(ODD))[3])
    garbled.key.append("extra")
    bad = garbled.SerializeToString()
    for name, data in (("garbled", b"\xff\xff\xff"), ("unequal", bad)):

        def edit(i: int, topic: str, d: bytes, data: bytes = data) -> bytes:
            return data if i == target else d

        out = tmp_path / f"{name}.mcap"
        rewrite(src, out, edit)
        replay = LogReplay([out], redecide=False)
        replay.run(Visitor())
        assert replay.undecodable == 1, name
