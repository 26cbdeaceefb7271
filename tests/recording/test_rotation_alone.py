"""Every rotated file audits alone: its `Snapshot` carries the input state the files before it
left, so re-deciding its rows alone gives what the same rows give inside the whole set, at
every rotation point of several logs (rotations land in the scenario's faults: the refused
command at 2 s, the pose dropout at 4-4.5 s, the silent detector at 6-7 s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from replay.audit.run import AuditOptions, audit_logs
from replay.logsession import Core
from replay.recompute import LogReplay, Recomputed, Visitor
from replay.scenario import ScenarioSpec, record_rotated
from tests.replay.conftest import START_NS


class _Rows(Visitor):
    """(stamp, drone) -> the recomputed row, for every logged decision."""

    def __init__(self) -> None:
        self.rows: dict[tuple[int, str], tuple[Any, ...]] = {}

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        assert rec is not None
        self.rows[(logged.stamp_ns, logged.drone_id)] = rec.row(int(logged.row))


def _rows(paths: list[Path]) -> dict[tuple[int, str], tuple[Any, ...]]:
    v = _Rows()
    LogReplay(paths).run(v)
    return v.rows


LOGS = [  # (drones, seconds, rotate every, flush every n ticks)
    (3, 8.0, 0.5, 7),
    (2, 8.0, 1.0, 13),
    (4, 7.5, 0.3, 5),
]


@pytest.mark.parametrize(("drones", "seconds", "rotate_s", "flush_ticks"), LOGS)
def test_every_rotated_file_audits_alone_as_in_its_set(
    tmp_path: Path, drones: int, seconds: float, rotate_s: float, flush_ticks: int
) -> None:
    files = record_rotated(
        tmp_path, ScenarioSpec(n_drones=drones), seconds, START_NS, rotate_s, flush_ticks
    )
    assert len(files) >= 6
    whole = _rows(files)
    assert len(whole) == drones * round(seconds * 50)
    whole_result = audit_logs(files, AuditOptions(chain_process=False))
    assert whole_result.report["command_compliance"]["recomputed_different"] == 0
    seen = 0
    for f in files:
        alone = _rows([f])
        seen += len(alone)
        assert alone == {k: whole[k] for k in alone}, f.name
        r = audit_logs([f], AuditOptions(chain_process=False)).report
        c = r["command_compliance"]
        assert c["violations"] == 0 and c["recomputed_different"] == 0, (f.name, c)
        assert r["verdict"] != "FAIL", (f.name, r["reasons"])
    assert seen == len(whole)


def test_the_snapshot_holds_the_last_inputs_and_refusals(tmp_path: Path) -> None:
    """The file opened right after the refused command at 2.0 s carries it."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    files = record_rotated(tmp_path, ScenarioSpec(n_drones=3), 2.2, START_NS, 2.0, 101)
    assert len(files) == 2
    with open(files[1], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = list(reader.iter_decoded_messages(log_time_order=False))
    topics = [ch.topic for _s, ch, _m, _d in msgs[:2]]
    assert topics == ["/fleetsafe/session", "/fleetsafe/snapshot"]
    snap = msgs[1][3]
    kept = [(e.topic, e.schema) for e in snap.entries]
    assert ("/detections/cam", "Detections") in kept
    for d in ("d00", "d01", "d02"):
        assert (f"/drone/{d}/pose", "Pose") in kept
    assert ("/drone/d00/cmd_vel", "VelocityCommand") in kept
    # d02's command was refused at 2.00 s and no valid one has come since tick 100 ... 101
    assert ("/fleetsafe/rejected", "Rejected") in kept
    assert all(e.file_seq == 0 for e in snap.entries)


def test_the_snapshot_gives_the_state_of_any_sequence_of_inputs_and_refusals() -> None:
    """Random interleavings of accepted and refused poses and commands of one drone: the
    snapshot's few records give the state (values, invalid flags, invalid reason) of them all."""
    import numpy as np

    from replay.apply import apply_input
    from replay.decode import INPUT_DECODERS
    from replay.logsession import Core
    from supervisor.core.capmodel import Timeouts
    from supervisor.core.inputs import Pose, Rejected, VelocityCommand
    from supervisor.core.state import DetectionState, FleetState
    from supervisor.recording import encoding, schemas
    from supervisor.recording.snapshot import StateSnapshot

    def core() -> Core:
        return Core(None, FleetState(["a"], [0]), DetectionState([]), Timeouts(), None)  # type: ignore[arg-type]

    def apply(c: Core, rec: encoding.Record) -> None:
        m = schemas.CLASSES[rec[2]].FromString(rec[3])
        kind, recv_ns, value = INPUT_DECODERS[rec[2]](m)
        apply_input(c, kind, recv_ns, value)

    rng = np.random.default_rng(3)
    for trial in range(300):
        full, snap = core(), StateSnapshot()
        for k in range(int(rng.integers(1, 12))):
            t = 1_000 + k
            op = int(rng.integers(0, 5))
            if op == 0:
                rec = encoding.encode_pose(Pose("a", t, (k, 0, 0), (1, 0, 0, 0), (0, k, 0)), t)
            elif op == 1:
                rec = encoding.encode_command(VelocityCommand("a", t, (k, 0, 0)), t)
            else:
                what = ("pose", "cmd_vel", "pose")[op - 2]
                detail = "key: refused" if op == 4 else f"velocity_mps: bad {k}"
                key = f"fleetsafe/drone/a/{what}"
                refusal = Rejected(key, "a", None, f"{what}: {detail}")
                rec = encoding.encode_rejected("rejected", refusal, t)
            apply(full, rec)
            snap.observe((*rec, 0, k))
        alone = core()
        for e in snap.entries():
            apply(alone, e[:4])
        f, g = full.fleet, alone.fleet
        assert f.invalid_reason == g.invalid_reason, trial
        for name in ("position_m", "velocity_mps", "pose_stamp_ns", "pose_invalid",
                     "cmd_velocity_mps", "cmd_stamp_ns", "cmd_invalid"):  # fmt: skip
            assert np.array_equal(getattr(f, name), getattr(g, name)), (trial, name)
