"""The verdict's rules one by one (replay/audit/verdict.py, docs/recording.md "Verdict").

A minimal report that passes, then each rule switched on alone: the word it gives and the
reason it states. The end-to-end tests (tests/replay, tests/recording) reach these rules through
real logs; this table pins each rule's own threshold and wording, which mutation testing of
verdict.py showed the end-to-end tests alone do not (docs/mutation.md).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import pytest

from replay.audit.verdict import RANK, exit_code, verdict
from replay.evidence import NO_EVIDENCE

Report = dict[str, Any]


def base() -> Report:
    """What a clean one-file log's audit report holds, as far as the verdict reads it."""
    return {
        "evidence": {"given": ["/logs/a.mcap"], "read": ["/logs/a.mcap"], "refused": []},
        "files": [{"file": "/logs/a.mcap", "complete": True, "recovered_bytes": 900,
                   "size_bytes": 900}],
        "hash_chain": {"files": [{"file": "a.mcap", "broken_at_record": None,
                                  "broken_after_record": None, "verified_records": 40,
                                  "unverified_tail_records": 0, "dropped_by_recorder": 0,
                                  "signature_problems": []}]},
        "command_compliance": {"decisions": 100, "violations": 0, "percent": 100.0,
                               "recomputed_different": 0},
        "errors": [],
        "undecodable_records": {"count": 0},
        "stale_inputs": {"all_handled": True},
        "exposure": {"contact_force_by_region": {
            "torso": {"within_limit": True, "measured_within_limit": True, "output_force_n": 50.0,
                      "limit_n": 110.0, "measured_force_n": 60.0, "measured_limit_n": 110.0}}},
        "gaps": {"count": 0},
        "state_compliance": {"percent": 100.0},
    }  # fmt: skip


def chain(rep: Report) -> dict[str, Any]:
    c: dict[str, Any] = rep["hash_chain"]["files"][0]
    return c


def _set(path: str, value: object) -> Callable[[Report], None]:
    def apply(rep: Report) -> None:
        *parents, last = path.split(".")
        node = rep
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        node[last] = value

    return apply


def _cut(rep: Report) -> None:
    rep["files"][0].update(complete=False, recovered_bytes=700)
    chain(rep).update(unverified_tail_records=5)


def _cut_before_any_checkpoint(rep: Report) -> None:
    _cut(rep)
    chain(rep).update(verified_records=0)


def _closed_with_tail(rep: Report) -> None:
    chain(rep).update(unverified_tail_records=1)  # one record is enough


def _broken(rep: Report) -> None:
    chain(rep).update(broken_at_record=17, broken_after_record=16, unverified_tail_records=23)


def _signatures(rep: Report) -> None:
    chain(rep)["signature_problems"] = ["checkpoint 3: signature does not verify", "x", "y"]


def _measured_force(rep: Report) -> None:
    rep["exposure"]["contact_force_by_region"]["torso"].update(
        measured_within_limit=False, measured_force_n=120.0
    )


def _output_force(rep: Report) -> None:
    rep["exposure"]["contact_force_by_region"]["torso"].update(
        within_limit=False, output_force_n=130.5, measured_within_limit=False
    )


RULES: list[tuple[str, Callable[[Report], None], str, str]] = [
    ("over cap", _set("command_compliance.violations", 2), "FAIL", "2 over cap"),
    ("not reproduced", _set("command_compliance.recomputed_different", 4), "FAIL",
     "4 decisions not reproduced from the logged inputs"),
    ("chain broken", _broken, "FAIL", "the hash chain is broken at record 17 (intact up to "
     "record 16)"),
    ("tail after a closed file's final checkpoint", _closed_with_tail, "FAIL",
     "a.mcap: edited: 1 records follow the last checkpoint of a file that was closed"),
    ("signatures", _signatures, "FAIL",
     "a.mcap: checkpoint 3: signature does not verify (and 2 more)"),
    ("session error", _set("errors", ["no Session record"]), "FAIL", "session: no Session record"),
    ("undecodable", _set("undecodable_records.count", 3), "FAIL",
     "3 records do not decode with the log's own schemas"),
    ("stale input", _set("stale_inputs.all_handled", False), "FAIL",
     "a stale-input episode was not answered conservatively"),
    ("force at output speed", _output_force, "FAIL",
     "torso: force limit not met: predicted 130.5 N > limit 110.0 N at output speed"),
    ("no readable file", _set("evidence.read", []), NO_EVIDENCE,
     "no evidence: none of the 1 paths given holds a readable MCAP log"),
    ("no decision", _set("command_compliance.decisions", 0), NO_EVIDENCE,
     "no evidence: the 1 files read hold no decision"),
    ("refused file", _set("evidence.refused", [{"file": "/logs/b.txt", "reason": "not an MCAP "
     "file"}]), "WARN", "refused b.txt: not an MCAP file"),
    ("cut", _cut, "WARN", "a.mcap: cut at byte 700 of 900: an unverified tail of 5 records after "
     "the last checkpoint (record 39); not evidence of editing"),
    ("cut before any checkpoint", _cut_before_any_checkpoint, "WARN",
     "an unverified tail of 5 records before the file's first checkpoint"),
    ("dropped", _set("hash_chain.files.0.dropped_by_recorder", 1), "WARN",
     "1 records dropped by the recorder (queue full)"),
    ("gaps", _set("gaps.count", 2), "WARN", "2 gaps in the record"),
    ("state compliance", _set("state_compliance.percent", 99.5), "WARN",
     "state compliance 99.50 %"),
    ("force at measured speed", _measured_force, "WARN",
     "torso: force at measured speed 120.0 N > limit 110.0 N"),
]  # fmt: skip


def test_the_clean_report_passes() -> None:
    assert verdict(base()) == ("PASS", [])


@pytest.mark.parametrize(("name", "apply", "word", "reason"), RULES, ids=[r[0] for r in RULES])
def test_each_rule_alone(
    name: str, apply: Callable[[Report], None], word: str, reason: str
) -> None:
    rep = base()
    apply(rep)
    got, reasons = verdict(rep)
    assert got == word, (name, reasons)
    assert any(reason in r for r in reasons), (reason, reasons)
    assert len(reasons) == 1, reasons


def test_one_decision_is_evidence_and_a_cut_after_the_first_checkpoint_says_so() -> None:
    rep = base()
    rep["command_compliance"]["decisions"] = 1
    assert verdict(rep) == ("PASS", [])
    _cut(rep)
    chain(rep)["verified_records"] = 1
    assert "after the last checkpoint (record 0)" in verdict(rep)[1][0]


def test_absent_optional_sections_pass() -> None:
    rep = base()
    rep["gaps"], rep["exposure"], rep["state_compliance"] = {}, {}, {}
    assert verdict(rep) == ("PASS", [])


def test_dropped_records_turn_an_unreproduced_decision_into_a_warning() -> None:
    rep = base()
    rep["command_compliance"]["recomputed_different"] = 4
    rep["hash_chain"]["files"][0]["dropped_by_recorder"] = 1
    word, reasons = verdict(rep)
    assert word == "WARN"
    assert reasons[0] == "4 decisions not reproduced from the logged inputs"


@pytest.mark.parametrize(
    ("over_logged_cap", "dropped", "word"),
    [(0, 1, "WARN"), (1, 1, "FAIL"), (0, 0, "FAIL"), (None, 1, "FAIL")],
)
def test_outputs_over_only_the_recomputed_cap_after_dropped_records_are_a_warning(
    over_logged_cap: int | None, dropped: int, word: str
) -> None:
    """Dropped records leave the recomputation without inputs the supervisor decided on: an
    output within its logged cap but over the recomputed one is then not judged a violation.
    One over its own logged cap always fails, as does any without drops, and a report that
    does not say (None: `over_logged_cap` absent) is read as the worst case."""
    rep = base()
    cc = rep["command_compliance"]
    cc.update(violations=3, percent=97.0, recomputed_different=3)
    if over_logged_cap is not None:
        cc["over_logged_cap"] = over_logged_cap
    chain(rep)["dropped_by_recorder"] = dropped
    got, reasons = verdict(rep)
    assert got == word, reasons
    if word == "WARN":
        assert reasons[0] == (
            "command compliance 97.0000 %: 3 over cap recomputed from the logged inputs, none "
            "over the cap logged with it: the recorder dropped records, which can explain it"
        )
    else:
        assert reasons[0] == "command compliance 97.0000 %: 3 over cap"


def test_a_broken_chain_is_not_also_reported_as_cut_or_tail() -> None:
    rep = base()
    _broken(rep)
    rep["files"][0]["complete"] = False
    word, reasons = verdict(rep)
    assert word == "FAIL" and len(reasons) == 1 and "broken at record 17" in reasons[0]


def test_signature_problems_are_worded_as_signatures_not_as_edits() -> None:
    rep = base()
    _signatures(rep)
    _closed_with_tail(rep)  # a tail too: the signature reason stands for the file
    word, reasons = verdict(rep)
    assert word == "FAIL" and reasons == ["a.mcap: checkpoint 3: signature does not verify "
                                          "(and 2 more)"]  # fmt: skip
    chain(rep)["signature_problems"] = ["only one"]
    assert verdict(rep)[1] == ["a.mcap: only one"]


def test_fail_outranks_no_evidence_which_outranks_warn_and_reasons_come_fails_first() -> None:
    rep = base()
    rep["gaps"]["count"] = 1
    rep["command_compliance"]["decisions"] = 0
    assert verdict(rep)[0] == NO_EVIDENCE
    rep["undecodable_records"]["count"] = 1
    word, reasons = verdict(rep)
    assert word == "FAIL"
    assert reasons == ["1 records do not decode with the log's own schemas",
                       "no evidence: the 1 files read hold no decision",
                       "1 gaps in the record"]  # fmt: skip
    assert RANK["PASS"] < RANK["WARN"] < RANK[NO_EVIDENCE] < RANK["FAIL"]


def test_exit_codes() -> None:
    assert [exit_code(w) for w in ("PASS", "WARN", NO_EVIDENCE, "FAIL")] == [0, 0, 3, 1]


def test_the_report_is_not_modified() -> None:
    rep = base()
    _cut(rep)
    before = copy.deepcopy(rep)
    verdict(rep)
    assert rep == before


def _marked(rep: Report, dropped: int, runs: int, violations_inside: int, different_inside: int
            ) -> None:  # fmt: skip
    """A log that marks its runs of drops (RecorderDropsBegin .. RecorderResync)."""
    chain(rep)["dropped_by_recorder"] = dropped
    rep["command_compliance"]["drop_runs"] = {
        "marked": True, "runs": runs, "violations_inside": violations_inside,
        "recomputed_different_inside": different_inside,
    }  # fmt: skip


@pytest.mark.parametrize(
    ("inside", "dropped", "word", "reason"),
    [
        (3, 40, "WARN", "command compliance 97.0000 %: 3 over cap recomputed from the logged "
         "inputs, each inside a run of records the recorder dropped and within the cap logged "
         "with it: the inputs the run took can explain it"),
        (2, 40, "FAIL", "command compliance 97.0000 %: 3 over cap: 1 of them outside the runs "
         "of records the recorder dropped, or over the cap logged with them"),
        (0, 40, "FAIL", "command compliance 97.0000 %: 3 over cap: 3 of them outside the runs "
         "of records the recorder dropped, or over the cap logged with them"),
        (0, 0, "FAIL", "command compliance 97.0000 %: 3 over cap"),
    ],
)  # fmt: skip
def test_a_log_that_marks_its_runs_of_drops_excuses_only_the_outputs_inside_them(
    inside: int, dropped: int, word: str, reason: str
) -> None:
    """Where the log marks each run of drops, a drop no longer excuses an output anywhere in
    the log: only one inside a run (and within its logged cap) is a warning. Outside, the
    recomputation had the supervisor's inputs (the run's resync) and its verdict stands."""
    rep = base()
    rep["command_compliance"].update(violations=3, percent=97.0, over_logged_cap=0)
    _marked(rep, dropped, 1 if dropped else 0, inside, 0)
    got, reasons = verdict(rep)
    assert got == word and reasons[0] == reason, reasons


@pytest.mark.parametrize(
    ("inside", "word", "reason"),
    [
        (4, "WARN", "4 decisions not reproduced from the logged inputs, each inside a run of "
         "records the recorder dropped"),
        (1, "FAIL", "4 decisions not reproduced from the logged inputs: 3 of them outside the "
         "runs of records the recorder dropped"),
    ],
)  # fmt: skip
def test_a_log_that_marks_its_runs_of_drops_excuses_only_the_differences_inside_them(
    inside: int, word: str, reason: str
) -> None:
    rep = base()
    rep["command_compliance"]["recomputed_different"] = 4
    _marked(rep, 40, 2, 0, inside)
    got, reasons = verdict(rep)
    assert got == word and reasons[0] == reason, reasons


def test_gaps_inside_runs_of_drops_are_said_to_be_the_recorders() -> None:
    rep = base()
    rep["gaps"] = {"count": 3, "in_drop_runs": 2}
    word, reasons = verdict(rep)
    assert word == "WARN"
    assert reasons == ["3 gaps in the record (2 of them inside runs of records the recorder "
                       "dropped)"]  # fmt: skip
