"""The chain across files and the place a break is reported: what mutation testing of
replay/audit/chain_check.py found no test for (docs/mutation.md).

- A rotated file's Session names the final hash of the file before it: a set with a file
  missing, or with a file from another set of the same session, FAILs at that link, and
  the second file of a set is checked like any later one.
- A file cut by a killed writer has no final checkpoint: the next file's link to it is not
  checked against a hash the dead writer never committed to (its successor continues from the
  last flushed checkpoint), so a restarted writer's set is not a FAIL.
- A deleted or duplicated record is reported at its own place, not at the next checkpoint.
"""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader

from replay.audit.run import AuditOptions, audit_logs
from replay.scenario import ScenarioSpec, record_rotated
from tests.replay.tamper import rewrite, topic_index

START_NS = 1_765_000_000_000_000_000
CHECKPOINT = "/fleetsafe/checkpoint"
LINK = "prev_chain_sha256 does not continue the previous file's chain"


def _set(tmp: Path, name: str, drones: int) -> list[Path]:
    out = tmp / name
    out.mkdir()
    return record_rotated(out, ScenarioSpec(n_drones=drones), 3.2, START_NS, 1.0, 10, "S")


def _chain(paths: list[Path]) -> dict:
    return audit_logs(paths, AuditOptions()).report["hash_chain"]


def test_a_whole_set_links_file_to_file(tmp_path: Path) -> None:
    files = _set(tmp_path, "a", 2)
    assert len(files) >= 3
    chain = _chain(files)
    assert chain["ok"], chain
    assert all(f["broken_at_record"] is None for f in chain["files"])


def test_a_missing_middle_file_breaks_the_link(tmp_path: Path) -> None:
    files = _set(tmp_path, "a", 2)
    chain = _chain([files[0], *files[2:]])
    assert not chain["ok"]
    by_name = {f["file"]: f for f in chain["files"]}
    third = by_name[files[2].name]
    assert any(LINK in p for p in third["problems"]), third
    assert by_name[files[0].name]["broken_at_record"] is None


def test_the_second_file_of_another_set_of_the_same_session_breaks_the_link(
    tmp_path: Path,
) -> None:
    a, b = _set(tmp_path, "a", 2), _set(tmp_path, "b", 3)  # same session id "S", other records
    chain = _chain([a[0], b[1]])
    second = {f["file"]: f for f in chain["files"]}[b[1].name]
    assert not chain["ok"] and any(LINK in p for p in second["problems"]), second
    assert _chain([a[0], a[1]])["ok"] and _chain([b[0], b[1]])["ok"]


def test_a_deleted_record_is_reported_at_its_place(tmp_path: Path) -> None:
    src = _set(tmp_path, "a", 2)[0]
    target = topic_index(src, "/drone/d01/pose", 5)
    out = tmp_path / "deleted.mcap"
    rewrite(src, out, lambda i, t, d: None if i == target else d)
    (f,) = _chain([out])["files"]
    assert f["broken_at_record"] == target, f
    assert any(f"chain broken at record {target} " in p for p in f["problems"]), f["problems"]
    # intact up to the last checkpoint before it: that checkpoint and every record before it
    with open(src, "rb") as fh:
        records = make_reader(fh).iter_messages(log_time_order=False)
        checkpoints = [i for i, (_s, ch, _m) in enumerate(records) if ch.topic == CHECKPOINT]
    last = max(i for i in checkpoints if i < target)
    assert f["broken_after_record"] == last + 1, (f, last)


def test_a_duplicated_record_is_reported_at_its_place(tmp_path: Path) -> None:
    src = _set(tmp_path, "a", 2)[0]
    target = topic_index(src, "/drone/d01/cmd_vel", 5)
    out = tmp_path / "duplicated.mcap"
    # the record written twice: the copy keeps the original's sequence number
    rewrite(src, out, lambda i, t, d: d, duplicate=target)
    (f,) = _chain([out])["files"]
    assert f["broken_at_record"] == target + 1, f
    assert any(f"chain broken at record {target + 1} " in p for p in f["problems"]), f["problems"]


def test_no_file_read_is_not_an_intact_chain(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a log")
    chain = _chain([junk])
    assert chain["ok"] is False, chain
