"""The verdict's rules that the rule table (test_verdict_rules.py) leaves out: operator stops
(moved against, not obeyed, obeyed late), a report of several files (a rule met on the first file
does not hide the second), and the exact wording of the counted reasons.

Found by mutation testing of replay/audit/verdict.py (docs/mutation.md, "the stop envelope, the
audit and the remaining core modules"): each test fails on a mutant the rule table let through.
"""

from __future__ import annotations

import copy
from typing import Any

from replay.audit.verdict import verdict
from tests.replay.test_verdict_rules import base

Report = dict[str, Any]


def with_stops(**stops: Any) -> Report:
    rep = base()
    rep["stops"] = stops
    return rep


def obeyed(stop_id: str, after_s: float | None, late: list[str] | None = None) -> dict[str, Any]:
    return {"stop_id": stop_id, "time_to_full_obedience_s": after_s, "late": late or []}


def test_stops_obeyed_in_time_pass() -> None:
    rep = with_stops(moved_against_count=0, stops=[obeyed("s1", 0.4), obeyed("s2", 0.1)])
    assert verdict(rep) == ("PASS", [])


def test_a_drone_moving_against_a_stop_fails() -> None:
    rep = with_stops(moved_against_count=2, stops=[obeyed("s1", 0.4)])
    assert verdict(rep) == ("FAIL", ["2 drones moved against an operator stop"])


def test_a_stop_not_every_drone_was_seen_to_obey_warns() -> None:
    rep = with_stops(moved_against_count=0, stops=[obeyed("s1", 0.4), obeyed("s2", None)])
    assert verdict(rep) == ("WARN", ["stop s2: not every drone in scope was seen to obey"])


def test_a_stop_obeyed_late_warns_and_names_the_late_drones() -> None:
    rep = with_stops(moved_against_count=0, stops=[obeyed("s1", 1.9, ["d1", "d4"])])
    assert verdict(rep) == ("WARN", ["stop s1: obeyed later than the response time by d1, d4"])


def second_file(rep: Report) -> dict[str, Any]:
    """Add a second file b.mcap to the report (clean) and return its chain entry."""
    chain = copy.deepcopy(rep["hash_chain"]["files"][0])
    chain["file"] = "b.mcap"
    rep["hash_chain"]["files"].append(chain)
    rep["files"].append(dict(rep["files"][0], file="/logs/b.mcap"))
    rep["evidence"]["given"].append("/logs/b.mcap")
    rep["evidence"]["read"].append("/logs/b.mcap")
    return chain


def test_a_broken_first_file_does_not_hide_a_tail_in_the_second() -> None:
    rep = base()
    second_file(rep).update(unverified_tail_records=3)
    rep["hash_chain"]["files"][0].update(broken_at_record=17, broken_after_record=16)
    word, reasons = verdict(rep)
    assert word == "FAIL" and len(reasons) == 2, reasons
    assert reasons[0].startswith("a.mcap: edited, deleted or reordered")
    assert reasons[1].startswith("b.mcap: edited: 3 records follow the last checkpoint")


def test_a_first_file_with_signature_problems_does_not_hide_a_cut_second() -> None:
    rep = base()
    second_file(rep).update(unverified_tail_records=4)
    rep["hash_chain"]["files"][0]["signature_problems"] = ["checkpoint 2: HMAC does not verify"]
    rep["files"][1].update(complete=False, recovered_bytes=800)
    word, reasons = verdict(rep)
    assert word == "FAIL"
    assert reasons == [
        "a.mcap: checkpoint 2: HMAC does not verify",
        "b.mcap: cut at byte 800 of 900: an unverified tail of 4 records after the last "
        "checkpoint (record 39); not evidence of editing",
    ]


def test_two_signature_problems_say_one_more() -> None:
    rep = base()
    rep["hash_chain"]["files"][0]["signature_problems"] = ["checkpoint 2: x", "checkpoint 3: y"]
    assert verdict(rep) == ("FAIL", ["a.mcap: checkpoint 2: x (and 1 more)"])


def test_an_unanswered_stale_input_episode_is_worded_exactly() -> None:
    rep = base()
    rep["stale_inputs"]["all_handled"] = False
    assert verdict(rep) == ("FAIL", ["a stale-input episode was not answered conservatively"])
