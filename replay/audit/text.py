"""The audit's terminal summary."""

from __future__ import annotations

from typing import Any


def drop_runs_line(rep: dict[str, Any]) -> str | None:
    """What the runs of records the recorder dropped leave to the recomputation, if any."""
    runs = rep["command_compliance"].get("drop_runs") or {}
    dropped = sum(f["dropped_by_recorder"] for f in rep["hash_chain"]["files"])
    if not dropped:
        return None
    if not runs.get("marked"):
        return (f"{dropped} records dropped by the recorder, where is not marked (a log from "
                "before runs of drops were): the whole log's recomputation lacks them")  # fmt: skip
    return (f"runs of records dropped by the recorder: {runs['runs']}, {runs['resyncs']} "
            f"resyncs of their inputs; decisions inside them: {runs['decisions_inside']} "
            f"({runs['violations_inside']} over the recomputed cap, "
            f"{runs['recomputed_different_inside']} not reproduced); every decision outside "
            "them recomputed from the supervisor's own inputs")  # fmt: skip


def _s(ns: int | None, t0: int | None) -> str:
    return "-" if ns is None or t0 is None else f"{(ns - t0) / 1e9:.2f} s"


def _cut(out: list[str], shown: int, total: int, in_json: int, where: str) -> None:
    """Say that a list was shortened, and where the rest is."""
    if shown < total:
        rest = "all in the JSON" if in_json >= total else f"the first {in_json} in the JSON"
        out.append(f"    ({shown} of {total} shown; {rest}: {where})")


def summary(rep: dict[str, Any]) -> str:
    out: list[str] = []
    files = rep["files"]
    t0 = next((f["first_log_time_ns"] for f in files if f["first_log_time_ns"]), None)
    out.append(f"fleetsafe audit: {rep['verdict']}")
    ev = rep["evidence"]
    out.append(f"  files read: {len(ev['read'])}; refused: {len(ev['refused'])}")
    for r in ev["refused"]:
        out.append(f"    refused {r['file']}: {r['reason']}")
    for f in files:
        out.append(f"  {f['file']}: {f['summary']}")
        if not f["complete"]:
            out.append(f"    last complete record at {_s(f['last_log_time_ns'], t0)} log time")
    s = rep.get("session") or {}
    if s:
        out.append(
            f"  session {s['session_id']} supervisor {s['supervisor_id']} "
            f"v{s['supervisor_version']}, policy {s['policy']}, {len(s['drones'])} drones"
        )
        for a in s["artifacts"]:
            out.append(f"    {a['name']}  sha256 {a['sha256'][:16]}")
    c = rep["command_compliance"]
    out.append(
        f"  command compliance: {c['within_cap']}/{c['decisions']} outputs within cap "
        f"({c['percent']:.3f} %)"
    )
    out.append(
        f"  recomputed decisions: {c['recomputed_identical']} identical, "
        f"{c['recomputed_different']} different"
    )
    for d, n in c.get("by_drone", {}).items():
        out.append(
            f"    {d}: {n['violations']} over cap, {n['recomputed_different']} not reproduced"
        )
    if (line := drop_runs_line(rep)) is not None:
        out.append(f"  {line}")
    st = rep["state_compliance"]
    if st:
        out.append(
            f"  state compliance: {st['within_cap']}/{st['pose_samples']} pose samples "
            f"within cap + {st['tolerance_mps']} m/s after the response time "
            f"({st['percent']:.2f} %), worst excess {st['worst_excess_mps']:.3f} m/s"
        )
    g = rep["gaps"]
    inside = g.get("in_drop_runs", 0)
    out.append(f"  gaps: {g.get('count', 0)}" + (
        f" ({inside} inside runs of records the recorder dropped)" if inside else ""))  # fmt: skip
    listed = g.get("gaps", [])
    for gap in listed[:8]:
        out.append(
            f"    {gap['stream']} silent {gap['duration_s']:.2f} s from {_s(gap['start_ns'], t0)}"
            + (" (records the recorder dropped)" if gap.get("in_drop_run") else "")
        )
    _cut(out, min(8, len(listed)), g.get("count", 0), len(listed), "gaps.gaps")
    e = rep["stale_inputs"]
    out.append(
        f"  stale-input episodes: {e['count']} "
        f"({'all' if e['all_handled'] else 'NOT all'} handled conservatively)"
    )
    eps = sorted(e["episodes"], key=lambda ep: ep["handled_conservatively"])  # NOT first
    for ep in eps[:10]:
        how = "ok" if ep["handled_conservatively"] else f"NOT HANDLED: {ep['detail']}"
        out.append(
            f"    {ep['drone_id']} {ep['kind']} at {_s(ep['start_ns'], t0)} for "
            f"{ep['duration_s']:.2f} s ({ep['decisions']} decisions): {how}"
        )
    _cut(out, min(10, len(eps)), e["count"], len(e["episodes"]), "stale_inputs.episodes")
    rf = rep.get("refused_inputs") or {}
    out.append(f"  refused inputs: {rf.get('count', 0)}")
    if rf.get("count"):
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(rf["by_kind"].items()))
        fields = ", ".join(f"{k} {n}" for k, n in sorted(rf["by_field"].items()))
        who = ", ".join(f"{k} {n}" for k, n in sorted(rf["by_drone"].items()))
        out.append(f"    by kind: {kinds}")
        out.append(f"    by field: {fields}")
        out.append(f"    by drone or source: {who}")
        for grp in rf["groups"][:8]:
            out.append(
                f"    {grp['count']} x {grp['kind']}.{grp['field']} from {grp['who']}, "
                f"{_s(grp['first_ns'], t0)}-{_s(grp['last_ns'], t0)}: {grp['example']}"
            )
        n = len(rf["groups"])
        _cut(out, min(8, n), n, n, "refused_inputs.groups")
    x = rep["exposure"]
    if x:
        cs = ", ".join(f"{d} {v:.1f} s" for d, v in sorted(x["collaborative_space_s"].items()))
        out.append(f"  time in collaborative space: {cs or 'none'}")
        zs = ", ".join(f"{k} {v:.1f} s" for k, v in sorted(x["policy_zone_s"].items()))
        out.append(f"  time in policy zones: {zs or 'none'}")
        out.append("  worst predicted contact force (force cap binding), by body region:")
        for rid, r in sorted(x["contact_force_by_region"].items()):
            mark = "ok" if r["within_limit"] else "OVER LIMIT"
            out.append(
                f"    {rid:16s} {r['output_force_n']:7.1f} N at output speed "
                f"{r.get('output_speed_mps', 0.0):.2f} m/s, limit {r['limit_n']:.1f} N "
                f"[{mark}]; at measured speed - {r['measured_speed_tolerance_mps']:g} m/s "
                f"{r['measured_force_n']:.1f} N"
            )
    sp = rep.get("stops") or {}
    if sp.get("count") or sp.get("refused_messages"):
        out.append(
            f"  operator stops: {sp['count']}; refused stop messages: {sp['refused_messages']}"
        )
        for stop in sp["stops"][:10]:
            full = stop["time_to_full_obedience_s"]
            obeyed = "NOT all obeyed" if full is None else f"all obeyed after {full:.2f} s"
            rel = _s(stop["released_ns"], t0) if stop["released_ns"] else "not released"
            out.append(
                f"    {stop['stop_id']} ({stop['action']} {stop['scope']}, by "
                f"{stop['operator_id']}) at {_s(stop['start_ns'], t0)}: "
                f"{len(stop['drones_at_stop'])} drones in scope, {obeyed}; released {rel}"
            )
            if stop.get("late"):
                out.append(f"      later than the response time: {', '.join(stop['late'])}")
        _cut(out, min(10, sp["count"]), sp["count"], sp["count"], "stops.stops")
        for m in sp["moved_against"][:8]:
            out.append(
                f"    ! {m['drone_id']} moved against {m['stop_id']}: {m['poses']} poses, "
                f"up to {m['worst_speed_mps']:.2f} m/s, from {_s(m['first_ns'], t0)}"
            )
    h = rep["hash_chain"]
    broken = any(f["broken_at_record"] is not None for f in h["files"])
    state = "no file to verify" if not h["files"] else "BROKEN" if broken else "VERIFIED"
    if any(f["signature_problems"] for f in h["files"]):
        state += "; signatures: NOT VERIFIED"
    out.append(f"  hash chain: {state}")
    for f in h["files"]:
        sig = f["signature"]
        out.append(
            f"    {f['file']}: {f['verified_records']}/{f['records']} records verified "
            f"by {f['checkpoints']} checkpoints, {sig}, "
            f"{'closed cleanly' if f['closed_cleanly'] else 'not closed'}, "
            f"{f['dropped_by_recorder']} dropped by the recorder"
        )
        out.extend(f"      ! {p}" for p in (f["problems"] + f["signature_problems"])[:5])
        n = len(f["problems"]) + len(f["signature_problems"])
        _cut(out, min(5, n), n, n, "hash_chain.files[].problems and .signature_problems")
    bad = rep.get("undecodable_records", {})
    if bad.get("count"):
        out.append(f"  records that do not decode with the log's schemas: {bad['count']}")
        out.extend(
            f"    {e['file']} record {e['sequence']} on {e['topic']} ({e['schema']}): {e['error']}"
            for e in bad["examples"][:3]
        )
        _cut(out, min(3, len(bad["examples"])), bad["count"], len(bad["examples"]),
             "undecodable_records.examples")  # fmt: skip
    for r in rep["reasons"]:
        out.append(f"  - {r}")
    return "\n".join(out)
