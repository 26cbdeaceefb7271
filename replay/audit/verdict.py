"""The audit's verdict from its report. docs/recording.md ("Verdict") states the same rules.

FAIL (exit 1):
- an output above its cap (logged or recomputed; a WARN instead when every such output is
  within the cap logged with it and the recorder dropped records, which can explain a
  recomputation from the logged inputs alone);
- a logged decision the logged inputs and profiles do not reproduce (a WARN instead when the
  recorder dropped records, which can explain it);
- edited, deleted or reordered: a file's hash chain broken at record k, records after the
  final checkpoint of a file that was closed, or a signature that does not verify or is not
  from a trusted key;
- a record that does not decode with the log's own schemas;
- a stale-input episode not answered conservatively;
- the force limit not met: a predicted contact force at the output speed above its region's
  limit while the force cap binds (`replay/audit/exposure.py`, the demo's same rule);
- a session that cannot be rebuilt;
- a drone measured moving against an operator stop: moving again, while in its scope, after
  it had obeyed (`replay/audit/stops.py`).
NO-EVIDENCE (exit 3) when nothing FAILs but there is nothing to judge: no path given is a
readable MCAP log, or the logs hold no decision.
WARN (exit 0):
- a refused file among readable ones (not an MCAP file, unreadable, no record);
- cut: a file that ends without its footer, with an unverified tail of N records after its
  last checkpoint (what a killed writer leaves; not evidence of editing);
- gaps; records dropped by the recorder; state compliance below 100 %;
- a predicted force at the *measured* speed above the limit once the cap has held for the
  response time (the drone's own tracking, which state compliance also reports);
- an operator stop that not every drone in its scope was seen to obey before the log ends
  or the stop is released, or that a drone obeyed later than its response time.
PASS otherwise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from replay.evidence import NO_EVIDENCE

RANK = {"PASS": 0, "WARN": 1, NO_EVIDENCE: 2, "FAIL": 3}


def _chain(rep: dict[str, Any], fail: list[str], warn: list[str]) -> None:
    complete = {Path(f["file"]).name: f for f in rep["files"]}
    for c in rep["hash_chain"]["files"]:
        name = c["file"]
        read = complete.get(name, {})
        if c["broken_at_record"] is not None:
            fail.append(
                f"{name}: edited, deleted or reordered: the hash chain is broken at record "
                f"{c['broken_at_record']} (intact up to record {c['broken_after_record']})"
            )
            continue
        if c.get("signature_problems"):
            continue  # FAILs below, worded as what they are: signatures, not edits
        tail = c["unverified_tail_records"]
        if read and not read["complete"]:
            last = c["verified_records"]
            where = (
                f"after the last checkpoint (record {last - 1})"
                if last
                else ("before the file's first checkpoint")
            )
            warn.append(
                f"{name}: cut at byte {read['recovered_bytes']} of {read['size_bytes']}: an "
                f"unverified tail of {tail} records {where}; not evidence of editing"
            )
        elif tail:
            fail.append(
                f"{name}: edited: {tail} records follow the last checkpoint of a file that was "
                "closed (a closed file ends with its final checkpoint)"
            )


def _recomputation(cmd: dict[str, Any], dropped: int, fail: list[str], warn: list[str]) -> None:
    """Outputs over the cap recomputed from the logged inputs, and decisions not reproduced
    from them. Both FAIL, but where records the recorder dropped can explain them: an output
    within the cap logged with it, or a decision not reproduced, inside a run of drops (the
    log marks each run and ends it with a resync of the inputs it took, drop_runs.py) is a
    WARN. A log from before the runs were marked says only how many were dropped, not where:
    there any drop excuses them all."""
    runs = cmd.get("drop_runs") or {}
    marked = bool(runs.get("marked"))
    if cmd["violations"]:
        msg = f"command compliance {cmd['percent']:.4f} %: {cmd['violations']} over cap"
        over_logged = cmd.get("over_logged_cap", cmd["violations"])
        inside = runs.get("violations_inside", 0) if marked else 0
        if marked and inside and inside == cmd["violations"]:
            warn.append(f"{msg} recomputed from the logged inputs, each inside a run of "
                        "records the recorder dropped and within the cap logged with it: the "
                        "inputs the run took can explain it")  # fmt: skip
        elif marked and dropped:
            rest = cmd["violations"] - inside
            fail.append(f"{msg}: {rest} of them outside the runs of records the recorder "
                        "dropped, or over the cap logged with them")  # fmt: skip
        elif not marked and dropped and not over_logged:
            # each over the cap recomputed from logged inputs only, and inputs were dropped
            warn.append(f"{msg} recomputed from the logged inputs, none over the cap logged "
                        "with it: the recorder dropped records, which can explain it")  # fmt: skip
        else:
            fail.append(msg)
    if cmd["recomputed_different"]:
        n = cmd["recomputed_different"]
        msg = f"{n} decisions not reproduced from the logged inputs"
        inside = runs.get("recomputed_different_inside", 0) if marked else 0
        if marked and inside == n:
            warn.append(f"{msg}, each inside a run of records the recorder dropped")
        elif marked and dropped:
            fail.append(f"{msg}: {n - inside} of them outside the runs of records the "
                        "recorder dropped")  # fmt: skip
        else:
            (warn if dropped and not marked else fail).append(msg)


def _dropped_reason(dropped: int, runs: dict[str, Any]) -> str:
    """What the recorder's drop count is made of: records a full queue refused, and items lost
    with a writer that failed or died (its successor's RecorderGap counts them, and says why)."""
    lost = min(dropped, int(runs.get("lost_with_writer", 0)))
    if not lost:
        return f"{dropped} records dropped by the recorder (queue full)"
    why = (runs.get("writer_failures") or ["a writer lost"])[0]
    if lost == dropped:
        return f"{dropped} records dropped by the recorder (lost with its writer: {why})"
    return (f"{dropped} records dropped by the recorder ({dropped - lost} by a full queue, "
            f"{lost} lost with its writer: {why})")  # fmt: skip


def verdict(rep: dict[str, Any]) -> tuple[str, list[str]]:
    """PASS, WARN, NO-EVIDENCE or FAIL, and every reason for it (the FAILs first)."""
    fail: list[str] = []
    none: list[str] = []
    warn: list[str] = []
    ev = rep["evidence"]
    for r in ev["refused"]:
        warn.append(f"refused {Path(r['file']).name}: {r['reason']}")
    cmd = rep["command_compliance"]
    if not ev["read"]:
        n = len(ev["given"])
        none.append(f"no evidence: none of the {n} paths given holds a readable MCAP log")
    elif cmd["decisions"] == 0:
        none.append(f"no evidence: the {len(ev['read'])} files read hold no decision")
    dropped = sum(f["dropped_by_recorder"] for f in rep["hash_chain"]["files"])
    _recomputation(cmd, dropped, fail, warn)
    _chain(rep, fail, warn)
    for c in rep["hash_chain"]["files"]:
        probs = c.get("signature_problems", [])
        if probs:
            more = f" (and {len(probs) - 1} more)" if len(probs) > 1 else ""
            fail.append(f"{c['file']}: {probs[0]}{more}")
    fail.extend(f"session: {e}" for e in rep["errors"])
    if rep["undecodable_records"]["count"]:
        n = rep["undecodable_records"]["count"]
        fail.append(f"{n} records do not decode with the log's own schemas")
    if not rep["stale_inputs"]["all_handled"]:
        fail.append("a stale-input episode was not answered conservatively")
    for rid, r in rep["exposure"].get("contact_force_by_region", {}).items():
        if not r["within_limit"]:
            f, lim = r["output_force_n"], r["limit_n"]
            fail.append(
                f"{rid}: force limit not met: predicted {f:.1f} N > limit {lim:.1f} N "
                "at output speed"
            )
        elif not r["measured_within_limit"]:
            f, lim = r["measured_force_n"], r["measured_limit_n"]
            warn.append(f"{rid}: force at measured speed {f:.1f} N > limit {lim:.1f} N")
    st = rep.get("stops") or {}
    if st.get("moved_against_count"):
        fail.append(f"{st['moved_against_count']} drones moved against an operator stop")
    for stop in st.get("stops", []):
        if stop["time_to_full_obedience_s"] is None:
            warn.append(f"stop {stop['stop_id']}: not every drone in scope was seen to obey")
        if stop.get("late"):
            late = ", ".join(stop["late"])
            warn.append(f"stop {stop['stop_id']}: obeyed later than the response time by {late}")
    if dropped:
        warn.append(_dropped_reason(dropped, cmd.get("drop_runs") or {}))
    if rep["gaps"].get("count"):
        inside = rep["gaps"].get("in_drop_runs", 0)
        warn.append(f"{rep['gaps']['count']} gaps in the record" + (
            f" ({inside} of them inside runs of records the recorder dropped)" if inside else ""
        ))  # fmt: skip
    if rep["state_compliance"].get("percent", 100.0) < 100.0:
        warn.append(f"state compliance {rep['state_compliance']['percent']:.2f} %")
    word = "FAIL" if fail else NO_EVIDENCE if none else "WARN" if warn else "PASS"
    return word, fail + none + warn


def exit_code(word: str) -> int:
    """0 PASS/WARN, 1 FAIL, 3 NO-EVIDENCE (replay.evidence.EXIT_NO_EVIDENCE)."""
    return {"FAIL": 1, NO_EVIDENCE: 3}.get(word, 0)
