"""No evidence, no PASS: empty and random inputs at every entry point, and the three causes of
a failed read (not MCAP; cut; edited, deleted or reordered) worded apart."""

from __future__ import annotations

import io
import os
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from replay.audit.run import audit_logs
from replay.evidence import EXIT_NO_EVIDENCE, NO_EVIDENCE
from replay.scenario import ScenarioSpec, record_scenario
from supervisor.cli import main
from supervisor.deploy.fleet_audit import fleet_audit
from tests.replay.conftest import START_NS
from tests.replay.tamper import rewrite, topic_index


def _cli(*argv: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue() + err.getvalue()


@pytest.fixture(scope="module")
def empties(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("empties")
    (root / "empty").mkdir()
    (root / "random").mkdir()
    (root / "random" / "x.mcap").write_bytes(os.urandom(4096))
    (root / "random.bin").write_bytes(os.urandom(4096))
    (root / "magic.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(4096))
    no_decisions = record_scenario(root / "nodec", ScenarioSpec(n_drones=2), 0.0, START_NS)
    return {
        "empty directory": root / "empty",
        "directory with a random .mcap": root / "random",
        "random-bytes file": root / "random.bin",
        "MCAP magic then random bytes": root / "magic.mcap",
        "a log with no decisions": no_decisions,
    }


CASES = [
    "empty directory",
    "directory with a random .mcap",
    "random-bytes file",
    "MCAP magic then random bytes",
    "a log with no decisions",
]


@pytest.mark.parametrize("case", CASES)
def test_audit_gives_no_evidence_and_says_what_it_refused(
    empties: dict[str, Path], case: str
) -> None:
    path = empties[case]
    result = audit_logs([path])
    assert result.verdict == NO_EVIDENCE
    ev = result.report["evidence"]
    if case == "a log with no decisions":
        assert ev["read"] == [str(path)] and not ev["refused"]
        assert "hold no decision" in result.reasons[0]
    else:
        assert not ev["read"] and ev["refused"]
        assert "none of the 1 paths given" in result.reasons[0]
    code, text = _cli("audit", str(path), "--progress", "off", "--processes", "1")
    assert code == EXIT_NO_EVIDENCE
    assert "fleetsafe audit: NO-EVIDENCE" in text and "PASS" not in text


@pytest.mark.parametrize("case", CASES)
def test_fleet_audit_gives_no_evidence(empties: dict[str, Path], case: str) -> None:
    rep = fleet_audit([empties[case]])
    assert rep["verdict"] == NO_EVIDENCE, rep["reasons"]
    code, text = _cli("fleet-audit", str(empties[case]))
    assert code != 0 and "fleet: PASS" not in text


@pytest.mark.parametrize("case", CASES)
def test_replay_gives_no_evidence(empties: dict[str, Path], case: str) -> None:
    code, text = _cli("replay", str(empties[case]))
    assert code == EXIT_NO_EVIDENCE
    assert "NO-EVIDENCE: nothing replayed" in text and "0 identical" not in text


@pytest.mark.parametrize("command", ["view", "play"])
def test_view_and_play_refuse_what_is_not_mcap(
    empties: dict[str, Path], command: str, tmp_path: Path
) -> None:
    for case in ("random-bytes file", "empty directory", "directory with a random .mcap"):
        extra = ["-o", str(tmp_path / "x.rrd")] if command == "view" else []
        code, text = _cli(command, str(empties[case]), *extra)
        assert code == 2, (case, text)
        assert f"fleetsafe {command}: refused" in text
    assert not (tmp_path / "x.rrd").exists()


def test_a_random_file_beside_a_real_log_is_refused_and_named(
    empties: dict[str, Path], small_log: Path
) -> None:
    result = audit_logs([small_log, empties["random-bytes file"]])
    assert result.verdict == "WARN"
    (refused,) = result.report["evidence"]["refused"]
    assert refused["reason"].startswith("not an MCAP file")
    assert result.report["evidence"]["read"] == [str(small_log)]
    assert any(r.startswith("refused random.bin: not an MCAP file") for r in result.reasons)


# ------------------------------------------------------------------ the three causes


def test_cut_log_reads_as_an_unverified_tail_not_as_tampering(
    small_log: Path, tmp_path: Path
) -> None:
    data = small_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    result = audit_logs([cut])
    assert result.verdict == "WARN"
    (c,) = result.report["hash_chain"]["files"]
    assert c["broken_at_record"] is None and c["unverified_tail_records"] >= 0
    (why,) = [r for r in result.reasons if "cut at byte" in r]
    assert f"unverified tail of {c['unverified_tail_records']} records after the last" in why
    assert "not evidence of editing" in why
    assert not any("edited" in r and "not evidence" not in r for r in result.reasons)


@pytest.mark.parametrize("how", ["edited", "deleted", "reordered"])
def test_tampered_log_reads_as_a_chain_broken_at_record_k(
    small_log: Path, tmp_path: Path, how: str
) -> None:
    k = topic_index(small_log, "/drone/d00/decision", 40)
    out = tmp_path / f"{how}.mcap"
    if how == "edited":
        rewrite(small_log, out, lambda i, t, d: d[:-1] + bytes([d[-1] ^ 1]) if i == k else d)
    elif how == "deleted":
        rewrite(small_log, out, lambda i, t, d: None if i == k else d)
    else:
        rewrite(small_log, out, lambda i, t, d: d, swap=(k, k + 1))
    result = audit_logs([out])
    assert result.verdict == "FAIL"
    (c,) = result.report["hash_chain"]["files"]
    at = c["broken_at_record"]
    assert at is not None and c["broken_after_record"] <= k <= at
    assert any(
        f"edited, deleted or reordered: the hash chain is broken at record {at}" in r
        for r in result.reasons
    )
    assert not any("cut at byte" in r for r in result.reasons)
