"""One fleet record from the logs of several supervisor shards.

    python -m supervisor.deploy.fleet_audit logs/            # logs/<supervisor-id>/*.mcap
    python -m supervisor.deploy.fleet_audit a.mcap b.mcap --json fleet.json

Each shard records its own session (its own hash chain, its own files). This groups the files by
session, audits each session with the certification audit (`replay.audit`), and joins them per
drone: the decisions of every shard that served a drone, merged in time, give the drone's
coverage and its longest gap in the fleet record (a handover, or the tail a killed shard lost).
Verdict: the worst of the shards' (PASS < WARN < NO-EVIDENCE < FAIL); FAIL also when a drone
has no decision at all; NO-EVIDENCE (exit 3) when no path holds a readable log of any shard.
Paths that are not MCAP logs are refused and listed with their reason (`replay.evidence`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from replay.audit.run import AuditOptions, audit_logs
from replay.audit.verdict import RANK as _RANK
from replay.audit.verdict import exit_code
from replay.evidence import NO_EVIDENCE, Screen, screen
from replay.recompute import LogReplay, Visitor
from supervisor.arguments import output_file


@dataclass
class ShardRecord:
    session_id: str
    supervisor_id: str
    files: list[Path] = field(default_factory=list)
    stamps_ns: dict[str, list[int]] = field(default_factory=dict)  # drone -> decision stamps
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def last_stamp_ns(self) -> int | None:
        return max((s[-1] for s in self.stamps_ns.values() if s), default=None)


class _Collect(Visitor):
    """Session ids per file and the decision stamps per drone (no re-deciding)."""

    def __init__(self) -> None:
        self.shards: dict[str, ShardRecord] = {}
        self.current: ShardRecord | None = None
        self.path: Path | None = None

    def on_file(self, path: Path, reader: Any) -> None:
        self.path = path
        self.current = None

    def on_session(self, session: Any, core: Any, error: str | None) -> None:
        rec = self.shards.setdefault(
            session.session_id, ShardRecord(session.session_id, session.supervisor_id)
        )
        if self.path is not None and self.path not in rec.files:
            rec.files.append(self.path)
        self.current = rec

    def on_decision(self, logged: Any, rec: Any, core: Any) -> None:
        if self.current is not None:
            self.current.stamps_ns.setdefault(logged.drone_id, []).append(int(logged.stamp_ns))


def expand(paths: Iterable[Path]) -> list[Path]:
    """The readable logs: files as given, directories searched recursively for *.mcap (names
    sorted per folder); what is not an MCAP file is left out (`screen` says why)."""
    return screen(paths).readable


def collect(paths: Sequence[Path]) -> dict[str, ShardRecord]:
    visitor = _Collect()
    for path in paths:  # one file at a time: a file's sessions never leak into the next
        LogReplay([path], redecide=False).run(visitor)
    return visitor.shards


def fleet_audit(paths: Sequence[Path], options: AuditOptions | None = None) -> dict[str, Any]:
    scr: Screen = screen(paths)
    shards = collect(scr.readable)
    verdict = "PASS"
    reasons: list[str] = []
    seen = {str(f) for r in shards.values() for f in r.files}
    refused = scr.refused + [
        {"file": str(p), "reason": "no fleetsafe Session record could be read"}
        for p in scr.readable
        if str(p) not in seen
    ]
    for r in refused:
        verdict = "WARN"
        reasons.append(f"refused {r['file']}: {r['reason']}")
    no_decisions = bool(shards) and not any(
        s for r in shards.values() for s in r.stamps_ns.values()
    )
    if not shards or no_decisions:
        verdict = NO_EVIDENCE
        why = (
            "the shards' logs hold no decision"
            if shards
            else (f"none of the {len(list(paths))} paths holds a shard's log")
        )
        reasons.insert(0, f"no evidence: {why}")
    for rec in shards.values():
        result = audit_logs(rec.files, options)
        rec.report = result.report
        if _RANK[result.verdict] > _RANK[verdict]:  # FAIL > NO-EVIDENCE > WARN > PASS
            verdict = result.verdict
        reasons += [f"{rec.supervisor_id}: {r}" for r in result.reasons]
    drones: dict[str, dict[str, Any]] = {}
    all_ids = sorted(
        {d for r in shards.values() for d in (r.report.get("session") or {}).get("drones", [])}
    )
    for d in all_ids:
        stamps = np.sort(
            np.concatenate(
                [np.asarray(r.stamps_ns.get(d, []), dtype=np.int64) for r in shards.values()]
            )
        )
        served_by = sorted(r.supervisor_id for r in shards.values() if r.stamps_ns.get(d))
        gap_ms = float(np.max(np.diff(stamps)) / 1e6) if stamps.size > 1 else None
        drones[d] = {"decisions": int(stamps.size), "served_by": served_by, "max_gap_ms": gap_ms}
        if stamps.size == 0 and not no_decisions:
            verdict = "FAIL"
            reasons.append(f"{d}: no decision in any shard's log")
    return {
        "verdict": verdict,
        "reasons": reasons,
        "evidence": {
            "given": [str(p) for p in paths],
            "read": sorted(seen),
            "refused": refused,
        },
        "shards": [
            {
                "supervisor_id": r.supervisor_id,
                "session_id": r.session_id,
                "files": [str(f) for f in r.files],
                "verdict": r.report.get("verdict"),
                "complete": all(f["complete"] for f in r.report.get("files", [])),
                "unreadable_bytes": sum(f["unreadable_bytes"] for f in r.report.get("files", [])),
                "decisions": sum(len(s) for s in r.stamps_ns.values()),
                "last_decision_ns": r.last_stamp_ns,
            }
            for r in shards.values()
        ],
        "drones": drones,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs",
        nargs="+",
        type=Path,  # replay.evidence refuses what is not a log, and says why
        metavar="LOG",
        help="shard log files, or directories searched for *.mcap",
    )
    parser.add_argument("--json", type=output_file, help="write the fleet verdict here")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m supervisor.deploy.fleet_audit")
    add_arguments(parser)
    return run(parser.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    rep = fleet_audit(args.logs)
    ev = rep["evidence"]
    print(f"files read: {len(ev['read'])}; refused: {len(ev['refused'])}")
    for r in ev["refused"]:
        print(f"  refused {r['file']}: {r['reason']}")
    for s in rep["shards"]:
        state = "complete" if s["complete"] else f"TRUNCATED ({s['unreadable_bytes']} B lost)"
        print(f"{s['supervisor_id']}: {s['verdict']}, {s['decisions']} decisions, {state}")
    worst = max((d["max_gap_ms"] or 0.0 for d in rep["drones"].values()), default=0.0)
    print(f"fleet: {rep['verdict']}, {len(rep['drones'])} drones, longest gap {worst:.0f} ms")
    for r in rep["reasons"]:
        print(f"  {r}")
    if args.json is not None:
        args.json.write_text(json.dumps(rep, indent=2, default=str))
    return exit_code(rep["verdict"])


if __name__ == "__main__":
    sys.exit(main())
