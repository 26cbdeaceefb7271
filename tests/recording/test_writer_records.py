"""The writer process's records, byte for byte, against encodings made in this process from the
objects themselves with the generated protobuf classes.

test_transfer.py holds inputs and per-drone decision records to the in-process encoders on a
faulted scenario. Here the rest: a `Decisions` record (the default per-batch format) is exactly
the per-drone `Decision` records of its rows laid out as columns (built here with
`schemas.DecisionsMsg`), for batches that reach every binding (operator stops and the
closing-speed model included, which the scenario never does), and inputs with the values a
hand-written encoder or a shortcut would get wrong: -0.0, NaN, infinities, integers where
floats are expected, negative and 64-bit stamps, empty and non-ASCII names.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

import numpy as np
import pytest

from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.core.inputs import Detections, Person, Pose, Rejected, VelocityCommand
from supervisor.core.reasons import Binding
from supervisor.recording import decision_columns, encoding, schemas, transfer
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000
VECTORS = ("limited_velocity_mps", "command_velocity_mps")
HEAD = ("stamp_ns", "batch_seq", "batch_size", "subset_rows")


class _Inputs:
    def on_input(self, *args: object) -> None:
        return None

    def on_decisions(self, batch: object, rows: object, reasons: object = None) -> None:
        return None


def _every_binding(b: DecisionBatch) -> DecisionBatch:
    """`b` with its rows bound, in turn, by every binding there is: stops (hold and land, by
    two stops), the closing-speed model (a person and "a person", a per-row model), zones
    (a no-fly one), invalid inputs with and without a detail."""
    n = len(b.drone_ids)
    all_codes = np.array([int(c) for c in Binding])
    codes = all_codes[(np.arange(n) + b.now_ns // PERIOD_NS) % len(all_codes)]
    return dataclasses.replace(
        b,
        binding=codes,
        cap_mps=np.where(codes == int(Binding.ZONE), 0.0, b.cap_mps),
        zone_index=np.where(codes == int(Binding.ZONE), 0, b.zone_index),
        zone_ids=b.zone_ids or ("hall",),
        stop_index=np.arange(n, dtype=np.int64) % 3 - 1,
        stop_labels=("op/a", "interlock/b"),
        separation_model=tuple(("closing", "speed")[i % 2] for i in range(n)),
        closing_person=np.arange(n, dtype=np.int64) % 2 - 1 if b.person_ids else np.full(n, -1),
        closing_cap_mps=np.linspace(0.25, 1.75, n),
        invalid_reason=tuple(("nan in pose", None, "")[i % 3] for i in range(n)),
    )


@pytest.fixture(scope="module")
def batches() -> tuple[SyntheticFleet, list[DecisionBatch]]:
    """8 s of 5 drones (a pose dropout, a rejected command, a silent detector), every batch
    also with every binding laid over it."""
    fleet = SyntheticFleet(ScenarioSpec(n_drones=5, faults=True), START_NS)
    out = [fleet.step(_Inputs(), START_NS + k * PERIOD_NS) for k in range(400)]
    return fleet, out + [_every_binding(b) for b in out[::7]]


def _columns(per_drone: list[bytes], batch_seq: int, size: int) -> bytes:
    """The `Decisions` record of a batch whose per-drone records are `per_drone`, built from
    them column by column."""
    rows = [schemas.DecisionMsg.FromString(r) for r in per_drone]
    m = schemas.DecisionsMsg(batch_seq=batch_seq, batch_size=size)
    if rows:
        m.stamp_ns = rows[0].stamp_ns
        m.subset_rows.extend(rows[0].subset_rows)
    for name in decision_columns._COLUMNS:
        getattr(m, name).extend([getattr(r, name) for r in rows])
    for name in VECTORS:
        getattr(m, name).extend(
            [c for r in rows for c in (lambda v: (v.x, v.y, v.z))(getattr(r, name))]
        )
    return bytes(m.SerializeToString())


def test_the_reference_covers_every_column() -> None:
    """A field added to `Decisions` must be added to the reference above too."""
    fields = {f.name for f in schemas.DecisionsMsg.DESCRIPTOR.fields}
    assert fields == set(HEAD) | set(decision_columns._COLUMNS) | set(VECTORS)


@pytest.mark.parametrize(
    "rows_of",
    [lambda n: tuple(range(n)), lambda n: (0, n - 1), lambda n: (n - 2,)],
    ids=["whole", "some", "one"],
)
def test_a_batch_record_is_its_per_drone_records_as_columns(batches: Any, rows_of: Any) -> None:
    fleet, bs = batches
    index = {d: i for i, d in enumerate(fleet.ids)}
    bindings: set[int] = set()
    for seq, batch in enumerate(bs):
        rows = rows_of(len(batch.drone_ids))
        per_drone = [r[3] for r in encoding.encode_decisions(batch, rows, seq, index)]
        packed = transfer.pack_decisions(batch, rows, seq, index, tuple(fleet.ids))
        item = transfer.loads(transfer.dumps(packed))
        assert transfer.unpack(item, True) == [
            (decision_columns.DECISIONS_TOPIC, batch.now_ns, "Decisions",
             _columns(per_drone, seq, len(batch.drone_ids)))
        ]  # fmt: skip
        assert [r[3] for r in transfer.unpack(item, False)] == per_drone
        bindings.update(int(batch.binding[i]) for i in rows)
    assert bindings == {int(b) for b in Binding}


def test_subset_batches_in_both_formats(batches: Any) -> None:
    fleet, bs = batches
    index = {d: i for i, d in enumerate(fleet.ids)}
    now = bs[399].now_ns
    persons = fleet.detections.snapshot(now)
    for served in ([3, 1], [4], [0, 2, 1, 4]):
        batch = decide(fleet.model, fleet.fleet, persons, now, fleet.timeouts, rows=served)
        for b in (batch, _every_binding(batch)):
            rows = tuple(range(len(served)))
            per_drone = [r[3] for r in encoding.encode_decisions(b, rows, 7, index)]
            item = transfer.loads(
                transfer.dumps(transfer.pack_decisions(b, rows, 7, index, fleet.ids))
            )
            assert transfer.unpack(item, True)[0][3] == _columns(per_drone, 7, len(served))
            assert [r[3] for r in transfer.unpack(item, False)] == per_drone


ODD_FLOATS = (0.0, -0.0, 1.5, -2.25, math.nan, math.inf, -math.inf, 1e-310, 3, 0, -7)
# a NaN with a payload and a negative NaN: copied as bytes or spelled as floats, the same bits
ODD_NANS = tuple(struct.unpack("<d", struct.pack("<Q", q))[0]
                 for q in (0x7FF8_0000_0000_0123, 0xFFF8_0000_0000_0000))  # fmt: skip


def test_a_batch_record_keeps_odd_doubles_bit_for_bit(batches: Any) -> None:
    """The `Decisions` record's double columns are copied from the packed bytes
    (`decision_columns.packed_doubles`), not extended from floats: every one of them, with
    -0.0, NaNs (a payload, a sign), infinities and a subnormal in it, gives the record that
    the per-drone records of its rows laid out as columns give."""
    fleet, bs = batches
    index = {d: i for i, d in enumerate(fleet.ids)}
    odd = (*ODD_FLOATS, *ODD_NANS)
    for seq, batch in enumerate(bs[::40]):
        b = _every_binding(batch)
        n = len(b.drone_ids)
        changes = {}
        for j, name in enumerate(decision_columns.DOUBLES):
            width = 3 if name in VECTORS else 1
            values = [float(odd[(seq + j + k) % len(odd)]) for k in range(n * width)]
            column = np.array(values, dtype=np.float64)
            changes[name] = column.reshape(n, 3) if width == 3 else column
        b = dataclasses.replace(b, **changes)
        rows = tuple(range(n))
        per_drone = [r[3] for r in encoding.encode_decisions(b, rows, seq, index)]
        packed = transfer.pack_decisions(b, rows, seq, index, tuple(fleet.ids))
        item = transfer.loads(transfer.dumps(packed))
        assert transfer.unpack(item, True)[0][3] == _columns(per_drone, seq, n)
        m = schemas.DecisionsMsg.FromString(transfer.unpack(item, True)[0][3])
        for name, column in changes.items():
            assert np.array(getattr(m, name), dtype=np.float64).tobytes() == column.tobytes()


ODD_STAMPS = (0, 1, -1, 2**63 - 1, -(2**63), 1_765_600_000_123_456_789)
ODD_NAMES = ("d7", "", "drone-ü-東", "a/b")


def _vec(k: int) -> tuple[Any, Any, Any]:
    n = len(ODD_FLOATS)
    if k % 9 == 4:
        return 0.0, 0.0, 0.0
    return ODD_FLOATS[k % n], ODD_FLOATS[(k // n) % n], ODD_FLOATS[(k * 7 + 3) % n]


def _odd_inputs() -> list[tuple[str, str, int, Any]]:
    out: list[tuple[str, str, int, Any]] = []
    for k in range(150):
        name = ODD_NAMES[k % len(ODD_NAMES)]
        stamp, recv = ODD_STAMPS[k % len(ODD_STAMPS)], ODD_STAMPS[(k + 2) % len(ODD_STAMPS)]
        key = f"fleetsafe/drone/{name}/x" if k % 5 else ""
        wxyz = (*_vec(k + 1), ODD_FLOATS[k % 4])
        out.append(("pose", key, recv, Pose(name, stamp, _vec(k), wxyz, _vec(k + 5))))
        cmd = VelocityCommand(name, stamp, _vec(k + 2), ODD_FLOATS[k % len(ODD_FLOATS)])
        out.append(("cmd_vel", key, recv, cmd))
        persons = tuple(
            Person(f"p{j}{name}", _vec(k + j), None if (k + j) % 3 else _vec(k - j),
                   None if j % 2 else ODD_FLOATS[k % 5], ODD_FLOATS[(k + j) % 3])
            for j in range(k % 4)
        )  # fmt: skip
        out.append(("detections", key, recv, Detections(name, stamp, persons)))
        out.append(("rejected", key, recv, Rejected(key, name or None, None, f"bad {k}")))
    return out


def test_inputs_with_odd_values_round_trip() -> None:
    """Through `unpack`, and through one `Unpacker` for the whole stream as the writer's loop
    runs it (its messages reused from record to record: a value left over from the record
    before, a zero after a non-zero, would show here)."""
    encoders = {
        "pose": encoding.encode_pose,
        "cmd_vel": encoding.encode_command,
        "detections": encoding.encode_detections,
    }
    for per_batch in (True, False):
        unpacker = transfer.Unpacker(per_batch)
        for kind, key, recv_ns, value in _odd_inputs():
            item = transfer.loads(transfer.dumps(transfer.pack_input(kind, key, recv_ns, value)))
            if kind == "rejected":
                direct = encoding.encode_rejected(kind, value, recv_ns)
            else:
                direct = encoders[kind](value, recv_ns, key)
            assert transfer.unpack(item) == [direct], (kind, value)
            assert unpacker.unpack(item) == [direct], (kind, value)


def test_the_in_process_encoders_are_fresh_messages() -> None:
    """The reference the writer is held to: `encode_pose` and `encode_command` give what a
    message built field by field with the generated classes gives."""
    for kind, key, recv_ns, value in _odd_inputs():
        if kind == "pose":
            m: Any = schemas.PoseMsg(recv_ns=recv_ns, stamp_ns=value.stamp_ns,
                                     drone_id=value.drone_id, key=key)  # fmt: skip
            _set(m.position_m, value.position_m)
            _set(m.velocity_mps, value.velocity_mps)
            q = m.orientation_wxyz
            q.w, q.x, q.y, q.z = (float(c) for c in value.orientation_wxyz)
            m.speed_mps = math.sqrt(sum(float(c) ** 2 for c in value.velocity_mps))
            assert encoding.encode_pose(value, recv_ns, key)[3] == m.SerializeToString()
        elif kind == "cmd_vel":
            m = schemas.VelocityCommandMsg(recv_ns=recv_ns, stamp_ns=value.stamp_ns,
                                           drone_id=value.drone_id, key=key,
                                           yaw_rate_rps=value.yaw_rate_rps)  # fmt: skip
            _set(m.velocity_mps, value.velocity_mps)
            m.speed_mps = math.sqrt(sum(float(c) ** 2 for c in value.velocity_mps))
            assert encoding.encode_command(value, recv_ns, key)[3] == m.SerializeToString()


def _set(v: Any, xyz: Any) -> None:
    v.x, v.y, v.z = (float(c) for c in xyz)


def test_columns_of_other_dtypes_pack_as_little_endian_64_bit(batches: Any) -> None:
    """A column in int32, big-endian or non-contiguous crosses as its 64-bit little-endian
    values, as the native one does."""
    fleet, bs = batches
    index = {d: i for i, d in enumerate(fleet.ids)}
    b = bs[250]
    odd = dataclasses.replace(
        b,
        binding=b.binding.astype(np.int32),
        cap_mps=b.cap_mps.astype(">f8"),
        limited_velocity_mps=np.asfortranarray(b.limited_velocity_mps),
        command_stamp_ns=b.command_stamp_ns.astype(">i8"),
    )
    for rows in ((0, 1, 2, 3, 4), (1, 3)):
        native = transfer.pack_decisions(b, rows, 3, index, tuple(fleet.ids))
        assert transfer.pack_decisions(odd, rows, 3, index, tuple(fleet.ids)) == native


def test_keyed_messages_follow_their_key_and_drone(monkeypatch: pytest.MonkeyPatch) -> None:
    """`encoding.KeyedRecords` keeps one message per key with its drone id: a key that
    another drone's input arrives on, a drone on two keys, and a writer that meets more keys
    than it keeps (it forgets them and starts again) still give a fresh message's bytes."""
    monkeypatch.setattr(encoding.KeyedRecords, "MAX_KEYS", 3)
    unpacker = transfer.Unpacker()
    for k in range(60):
        drone, key = ("a", "b", "c")[k % 3], ("k1", "k2", "k3", "k4", "k5")[k % 5 if k > 30 else 0]
        stamp = 1_765_600_000_000_000_000 + k
        cmd = VelocityCommand(drone, stamp, _vec(k), ODD_FLOATS[k % len(ODD_FLOATS)])
        pose = Pose(drone, stamp, _vec(k + 1), (*_vec(k + 2), ODD_FLOATS[k % 4]), _vec(k + 3))
        for kind, value, direct in (
            ("cmd_vel", cmd, encoding.encode_command(cmd, stamp + 1, key)),
            ("pose", pose, encoding.encode_pose(pose, stamp + 1, key)),
        ):
            item = transfer.loads(transfer.dumps(transfer.pack_input(kind, key, stamp + 1, value)))
            assert unpacker.unpack(item) == [direct], (k, kind)
