"""The per-batch decision format: a `Decisions` record spelled back into its rows is, field for
field, the `Decision` records the per-drone format writes for the same batch, and the audit
of a log in either format gives the same report."""

from __future__ import annotations

import functools
import io
import json
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest

import replay.audit.run as run
from replay.audit.run import AuditOptions, audit_logs
from replay.audit.tail_proc import TailJob
from replay.decisions import DecisionCount, logged_decisions
from replay.reader import LogReader
from replay.recompute import LogReplay, Visitor
from replay.scenario import ScenarioSpec, SyntheticFleet, record_rotated, record_scenario
from supervisor.core.engine import decide
from supervisor.recording import decision_columns, schemas, transfer
from tests.replay.conftest import START_NS
from tests.replay.tamper import rewrite, topic_index

PERIOD_NS = 20_000_000


class _Inputs:
    def on_input(self, *args: object) -> None:
        return None

    def on_decisions(self, batch: object, rows: object, reasons: object = None) -> None:
        return None


@pytest.fixture(scope="module")
def faulted() -> tuple[SyntheticFleet, list[Any]]:
    """8 s of 5 drones: a pose dropout, a rejected command, a silent detector."""
    fleet = SyntheticFleet(ScenarioSpec(n_drones=5, faults=True), START_NS)
    batches = [fleet.step(_Inputs(), START_NS + k * PERIOD_NS) for k in range(400)]
    return fleet, batches


def _both(packed: transfer.Packed) -> tuple[list[Any], list[Any]]:
    """(the per-drone records decoded, the per-batch record spelled back into rows)."""
    item = transfer.loads(transfer.dumps(packed))
    per_drone = [schemas.DecisionMsg.FromString(r[3]) for r in transfer.unpack(item, False)]
    (record,) = transfer.unpack(item, True)
    topic, log_time_ns, schema, data = record
    assert (topic, schema) == (decision_columns.DECISIONS_TOPIC, "Decisions")
    m = schemas.DecisionsMsg.FromString(data)
    assert log_time_ns == m.stamp_ns
    return per_drone, decision_columns.rows(m)


def _bytes(row: Any) -> bytes:
    """A logged decision's serialized `Decision` message (a row of a `Decisions` record, or a
    per-drone record): equal field for field, NaN equal to NaN."""
    if isinstance(row, decision_columns.DecisionRow):
        row = decision_columns.as_message(row)
    return bytes(row.SerializeToString(deterministic=True))


def _same(a: list[Any], b: list[Any]) -> None:
    assert [_bytes(x) for x in a] == [_bytes(y) for y in b]


@pytest.mark.parametrize(
    "rows_of",
    [lambda n: tuple(range(n)), lambda n: (0, n - 1), lambda n: (n - 2,), lambda n: ()],
    ids=["whole", "some", "one", "none"],
)
def test_a_batch_record_is_its_rows(faulted: tuple[SyntheticFleet, list[Any]], rows_of) -> None:
    fleet, batches = faulted
    index = {d: i for i, d in enumerate(fleet.ids)}
    bindings: set[str] = set()
    stale: set[str] = set()
    for seq, batch in enumerate(batches):
        packed = transfer.pack_decisions(
            batch, rows_of(len(batch.drone_ids)), seq, index, tuple(fleet.ids)
        )
        per_drone, per_batch = _both(packed)
        _same(per_drone, per_batch)
        bindings.update(d.binding for d in per_drone)
        stale.update(d.stale_source_id for d in per_drone)
    if len(rows_of(5)) == 5:  # the faults reach the rows compared: hovers, a silent source
        assert {"pose_stale", "command_invalid", "force", "zone"} <= bindings, bindings
        assert "cam" in stale


def test_a_subset_batch_in_arrival_order_names_its_fleet_rows(
    faulted: tuple[SyntheticFleet, list[Any]],
) -> None:
    fleet, batches = faulted
    index = {d: i for i, d in enumerate(fleet.ids)}
    now = batches[-1].now_ns
    persons = fleet.detections.snapshot(now)
    for served in ([3, 1], [4], [0, 2, 1, 4]):
        batch = decide(fleet.model, fleet.fleet, persons, now, fleet.timeouts, rows=served)
        rows = tuple(range(len(served)))
        per_drone, per_batch = _both(transfer.pack_decisions(batch, rows, 7, index, fleet.ids))
        _same(per_drone, per_batch)
        assert list(per_batch[0].subset_rows) == served
        assert [d.fleet_row for d in per_batch] == served
        assert all(not d.subset_rows for d in per_batch[1:])


def test_a_column_of_the_wrong_length_is_refused(faulted: tuple[SyntheticFleet, list[Any]]) -> None:
    fleet, batches = faulted
    index = {d: i for i, d in enumerate(fleet.ids)}
    packed = transfer.pack_decisions(batches[10], (0, 1, 2), 10, index, tuple(fleet.ids))
    (record,) = transfer.unpack(transfer.loads(transfer.dumps(packed)), True)
    m = schemas.DecisionsMsg.FromString(record[3])
    del m.reason[-1]
    with pytest.raises(decision_columns.ColumnsError, match="column reason has 2 entries"):
        decision_columns.rows(m)
    m = schemas.DecisionsMsg.FromString(record[3])
    m.limited_velocity_mps.append(0.0)
    with pytest.raises(decision_columns.ColumnsError, match="limited_velocity_mps has 10 values"):
        decision_columns.rows(m)


def _without_files(report: dict[str, Any]) -> str:
    """The report without what names or sizes the files (their records differ in number)."""
    r = json.loads(json.dumps(report, default=repr))
    for key in ("evidence", "files"):
        r.pop(key)
    for f in r["hash_chain"]["files"]:
        for key in ("file", "records", "verified_records"):
            f.pop(key, None)
    return json.dumps(r, sort_keys=True)


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same 12 s of the faulted 6-drone scenario, in each format."""
    spec = ScenarioSpec(n_drones=6, faults=True)
    out = tmp_path_factory.mktemp("formats")
    return {
        fmt: record_scenario(out / fmt, spec, 12.0, START_NS, decision_records=fmt)  # type: ignore[arg-type]
        for fmt in ("per_drone", "per_batch")
    }


def test_the_audit_of_either_format_is_the_same(two_logs: dict[str, Path]) -> None:
    reports = {fmt: audit_logs([p]) for fmt, p in two_logs.items()}
    assert reports["per_batch"].verdict == reports["per_drone"].verdict
    cc = reports["per_batch"].report["command_compliance"]
    assert cc["decisions"] == 12 * 50 * 6 and cc["recomputed_different"] == 0
    assert reports["per_batch"].report["stale_inputs"]["episodes"]
    assert _without_files(reports["per_batch"].report) == _without_files(
        reports["per_drone"].report
    )


@pytest.mark.parametrize("fraction", [0.0, 0.31, 0.5, 0.9])
def test_the_two_process_audit_of_a_per_batch_log_is_the_one_process_audit(
    two_logs: dict[str, Path], monkeypatch: pytest.MonkeyPatch, fraction: float
) -> None:
    log = two_logs["per_batch"]
    monkeypatch.setattr(run, "_split_at_bytes", lambda paths: round(fraction * log.stat().st_size))
    with mock.patch.object(run, "TailJob", functools.partial(TailJob, fork=False)):
        two = audit_logs([log], AuditOptions(chain_process=True)).report
    one = audit_logs([log]).report
    assert json.dumps(two, default=repr) == json.dumps(one, default=repr)


class _Rows(Visitor):
    def __init__(self) -> None:
        self.rows: list[bytes] = []

    def on_decision(self, logged: Any, rec: Any, core: Any) -> None:
        self.rows.append(_bytes(logged))


def test_replay_reads_the_same_rows_from_either_format(two_logs: dict[str, Path]) -> None:
    got = {}
    for fmt, path in two_logs.items():
        v = _Rows()
        LogReplay([path], redecide=False).run(v)
        got[fmt] = v.rows
    assert len(got["per_batch"]) == 12 * 50 * 6
    assert got["per_batch"] == got["per_drone"]


def test_a_truncated_per_batch_log_audits_what_it_holds(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    data = two_logs["per_batch"].read_bytes()
    decided = []
    for cut in np.linspace(300, len(data) - 1, 7).astype(int):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        assert not LogReader(io.BytesIO(data[:cut])).report.complete or cut == len(data)
        result = audit_logs([path])
        cc = result.report["command_compliance"]
        assert cc["recomputed_different"] == 0 and cc["violations"] == 0
        decided.append(cc["decisions"])
    assert decided == sorted(decided) and decided[-1] > 0


def test_a_rotated_per_batch_set_audits_as_one(tmp_path: Path) -> None:
    spec = ScenarioSpec(n_drones=3, faults=True)
    files = record_rotated(tmp_path, spec, 9.0, START_NS, 2.0, decision_records="per_batch")
    assert len(files) >= 3
    result = audit_logs(files)
    assert result.report["hash_chain"]["ok"]
    cc = result.report["command_compliance"]
    assert cc["decisions"] == 9 * 50 * 3 and cc["recomputed_different"] == 0


def test_logged_decisions_reads_either_format_alike(two_logs: dict[str, Path]) -> None:
    rows = {fmt: [_bytes(d) for d in logged_decisions([p])] for fmt, p in two_logs.items()}
    assert len(rows["per_batch"]) == 12 * 50 * 6 and rows["per_batch"] == rows["per_drone"]


def test_logged_decisions_skips_and_counts_a_record_that_does_not_decode(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    src = two_logs["per_batch"]
    target = topic_index(src, decision_columns.DECISIONS_TOPIC, 40)
    out = tmp_path / "bad.mcap"
    rewrite(src, out, lambda i, topic, data: b"\xff\xff\xff" if i == target else data)
    count = DecisionCount()
    rows = list(logged_decisions([out], count))
    assert count.undecodable == 1 and len(rows) == 12 * 50 * 6 - 6


def test_an_edited_row_of_a_batch_record_fails_the_audit(
    two_logs: dict[str, Path], tmp_path: Path
) -> None:
    """One field of one row of one `Decisions` record raised: the chain breaks, the row's
    recomputation differs, and the verdict is FAIL."""
    src = two_logs["per_batch"]
    target = topic_index(src, decision_columns.DECISIONS_TOPIC, 300)

    def edit(i: int, topic: str, data: bytes) -> bytes:
        if i != target:
            return data
        m = schemas.DecisionsMsg.FromString(data)
        m.force_cap_mps[2] += 0.25
        return m.SerializeToString()

    out = tmp_path / "edited.mcap"
    rewrite(src, out, edit)
    result = audit_logs([out])
    assert result.verdict == "FAIL"
    assert not result.report["hash_chain"]["ok"]
    cc = result.report["command_compliance"]
    assert cc["recomputed_different"] == 1
    (example,) = cc["mismatch_examples"]
    assert "force_cap_mps" in json.dumps(example)


def test_a_row_has_every_field_of_a_decision_message() -> None:
    """Whatever a reader takes from a per-drone `Decision`, a per-batch row has too."""
    fields = {f.name for f in schemas.DecisionMsg.DESCRIPTOR.fields}
    assert set(decision_columns.DecisionRow._fields) == fields
    columns = {f.name for f in schemas.DecisionsMsg.DESCRIPTOR.fields}
    assert columns == fields - {"flag_labels", "batch_rows"}
