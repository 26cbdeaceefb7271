"""What the recorder hands its writer, unpacked there, is byte for byte what the log would
hold had the records been encoded from the objects themselves."""

from __future__ import annotations

import pytest

from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.decision import DecisionBatch
from supervisor.core.engine import decide
from supervisor.recording import encoding, transfer
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000


class _Capture:
    def __init__(self) -> None:
        self.inputs: list[tuple[str, str, int, object]] = []

    def on_input(self, kind: str, key: str, recv_ns: int, value: object) -> None:
        self.inputs.append((kind, key, recv_ns, value))

    def on_decisions(self, batch: object, rows: object, reasons: object = None) -> None:
        return None


@pytest.fixture(scope="module")
def fleet_run() -> tuple[SyntheticFleet, list, list]:
    fleet = SyntheticFleet(ScenarioSpec(n_drones=5, faults=True), START_NS)
    cap = _Capture()
    batches = []
    for k in range(400):  # 8 s: a pose dropout, a rejected command, a silent detector
        now = START_NS + k * PERIOD_NS
        batches.append(fleet.step(cap, now))
    return fleet, cap.inputs, batches


def test_inputs_round_trip(fleet_run: tuple[SyntheticFleet, list, list]) -> None:
    _, inputs, _ = fleet_run
    kinds = {kind for kind, *_ in inputs}
    assert kinds == {"pose", "cmd_vel", "detections", "rejected"}
    for kind, key, recv_ns, value in inputs:
        packed = transfer.loads(transfer.dumps(transfer.pack_input(kind, key, recv_ns, value)))
        if kind == "pose":
            direct = encoding.encode_pose(value, recv_ns, key)  # type: ignore[arg-type]
        elif kind == "cmd_vel":
            direct = encoding.encode_command(value, recv_ns, key)  # type: ignore[arg-type]
        elif kind == "detections":
            direct = encoding.encode_detections(value, recv_ns, key)  # type: ignore[arg-type]
        else:
            direct = encoding.encode_rejected(kind, value, recv_ns)  # type: ignore[arg-type]
        assert transfer.unpack(packed) == [direct]


@pytest.mark.parametrize(
    "rows_of",
    [
        lambda n: tuple(range(n)),  # every row: a tick's whole batch
        lambda n: (0, n - 1),  # some rows of a whole-fleet batch: watchdog outputs
        lambda n: (n - 2,),
    ],
)
def test_whole_fleet_batches_round_trip(fleet_run: tuple, rows_of) -> None:
    fleet, _, batches = fleet_run
    index = {d: i for i, d in enumerate(fleet.ids)}
    for seq, batch in enumerate(batches):
        rows = rows_of(len(batch.drone_ids))
        packed = transfer.pack_decisions(batch, rows, seq, index, tuple(fleet.ids))
        got = transfer.unpack(transfer.loads(transfer.dumps(packed)))
        assert got == encoding.encode_decisions(batch, rows, seq, index)


def test_subset_batches_in_arrival_order_round_trip(fleet_run: tuple) -> None:
    fleet, _, batches = fleet_run
    index = {d: i for i, d in enumerate(fleet.ids)}
    now = batches[-1].now_ns
    persons = fleet.detections.snapshot(now)
    for served in ([3, 1], [4], [0, 2, 1, 4]):  # decide(..., rows=served), as the service does
        batch = decide(fleet.model, fleet.fleet, persons, now, fleet.timeouts, rows=served)
        rows = tuple(range(len(served)))
        packed = transfer.pack_decisions(batch, rows, 7, index, tuple(fleet.ids))
        got = transfer.unpack(transfer.loads(transfer.dumps(packed)))
        assert got == encoding.encode_decisions(batch, rows, 7, index)
        assert len(got) == len(served)


def _reason_column(records: list) -> list[str]:
    from supervisor.recording import schemas

    ((_, _, name, data),) = records
    assert name == "Decisions"
    m = schemas.DecisionsMsg()
    m.ParseFromString(data)
    return list(m.reason)


def test_a_batch_logs_the_reasons_the_decision_process_spelled(fleet_run: tuple) -> None:
    """The reasons handed over with a batch (the outputs', `Outputs.reasons`) are the record's
    reason column as they are; spelled alike, the record is byte for byte the one the writer
    spells itself; a list that does not fit the rows is left out and the writer spells them."""
    fleet, _, batches = fleet_run
    index = {d: i for i, d in enumerate(fleet.ids)}
    ids = tuple(fleet.ids)
    seen = set()

    def unpacked(batch: DecisionBatch, rows: tuple[int, ...], seq: int, reasons: object) -> list:
        packed = transfer.pack_decisions(batch, rows, seq, index, ids, reasons)  # type: ignore[arg-type]
        return transfer.unpack(transfer.loads(transfer.dumps(packed)), per_batch=True)

    for seq, b in enumerate(batches[::7]):
        rows = tuple(range(len(b.drone_ids)))[::2]
        said = [b.reason(r) for r in rows]
        seen.update(said)
        spelled = unpacked(b, rows, seq, None)
        assert unpacked(b, rows, seq, said) == spelled
        assert _reason_column(spelled) == said
        told = [f"told {r}" for r in rows]
        assert _reason_column(unpacked(b, rows, seq, told)) == told
        assert unpacked(b, rows, seq, said[:-1] or ["one too many"]) == spelled  # not one a row
        assert unpacked(b, rows, seq, [None] * len(rows)) == spelled  # not strings
    assert len(seen) > 5  # the faulted run's reasons: hovers, stale sources, caps
