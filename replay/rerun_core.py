"""`fleetsafe replay LOG...`: re-run a log's inputs through the current core and diff.

Deterministic: the core is driven in log time (each batch is re-decided at its logged
`now_ns`), never a clock. Exit 0 when every logged decision is reproduced exactly, 1 on any
difference, 2 when the log cannot be replayed, 3 (NO-EVIDENCE) when no path given is a readable
MCAP log or the logs hold no decision: nothing replayed is never "identical".
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replay import whatif_cli
from replay.evidence import EXIT_NO_EVIDENCE, Screen, refuse_unread, screen
from replay.logsession import Core
from replay.reader import LogMessage, ReadReport
from replay.recompute import STACK_BATCHES, LogReplay, Recomputed, Visitor, decision_diff
from supervisor.arguments import number_in


@dataclass
class Diff:
    stamp_ns: int
    drone_id: str
    fields: dict[str, tuple[Any, Any]]
    in_drop_run: bool = False  # inside a run of records the recorder dropped


@dataclass
class ReplayResult:
    decisions: int = 0
    diffs: list[Diff] = field(default_factory=list)
    n_diff: int = 0
    # of the differences, those inside a run of records the recorder dropped: the log lacks
    # inputs they were decided on (supervisor/recording/drop_runs.py)
    n_diff_in_drop_runs: int = 0
    errors: list[str] = field(default_factory=list)
    reports: list[ReadReport] = field(default_factory=list)
    undecodable: int = 0  # records that do not parse with the log's own schemas (skipped)
    paths: list[Path] = field(default_factory=list)  # the files read, with `reports`
    screen: Screen = field(default_factory=Screen)  # which paths were refused, and why

    @property
    def ok(self) -> bool:
        return self.n_diff == 0 and not self.errors and self.decisions > 0


class _DiffVisitor(Visitor):
    def __init__(self, result: ReplayResult, keep: int) -> None:
        self.result = result
        self.keep = keep
        # rows whose stack is not decided yet, and whether each lies inside a run of drops
        self.awaiting: list[tuple[Any, Recomputed, bool]] = []
        self.in_drop_run = False

    def on_recorder_drops(self, record: Any, begin: bool) -> None:
        self.in_drop_run = begin

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        if error:
            self.result.errors.append(error)

    def on_undecodable(self, path: Path, msg: LogMessage, error: str) -> None:
        r = self.result
        r.undecodable += 1
        if r.undecodable <= 10:
            r.errors.append(f"{path.name}: record {msg.sequence} on {msg.topic}: {error}")

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        r = self.result
        r.decisions += 1
        if rec is None:
            r.n_diff += 1
            r.n_diff_in_drop_runs += self.in_drop_run
        elif rec.pending:  # re-decided with later batches: compared at on_flushed
            self.awaiting.append((logged, rec, self.in_drop_run))
        else:
            self._compare(logged, rec, self.in_drop_run)

    def on_flushed(self) -> None:
        for logged, rec, in_run in self.awaiting:  # in file order
            self._compare(logged, rec, in_run)
        self.awaiting.clear()

    def _compare(self, logged: Any, rec: Recomputed, in_run: bool) -> None:
        r = self.result
        d = decision_diff(logged, rec, int(logged.row), with_reason=True)
        if d:
            r.n_diff += 1
            r.n_diff_in_drop_runs += in_run
            if len(r.diffs) < self.keep:
                r.diffs.append(Diff(logged.stamp_ns, logged.drone_id, d, in_run))


def replay_logs(paths: list[Path], keep: int = 20) -> ReplayResult:
    result = ReplayResult(screen=screen(paths))
    result.paths = result.screen.readable
    rep = LogReplay(result.paths, stack=STACK_BATCHES)  # the same decisions as one at a time
    rep.run(_DiffVisitor(result, keep))
    result.reports = rep.reports
    files = [{"file": str(p), "messages": r.messages, "error": r.error}
             for p, r in zip(result.paths, rep.reports, strict=True)]  # fmt: skip
    result.screen.refused += refuse_unread(files)
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs",
        nargs="+",
        type=Path,
        metavar="LOG",
        help="MCAP files, in order (what is not a log is refused with its reason)",
    )
    parser.add_argument(
        "--show", type=number_in(0, integer=True), default=10, help="differences to print"
    )
    whatif_cli.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if whatif_cli.wanted(args):  # overrides or --against: the what-if replay and its report
        return whatif_cli.run(args)
    result = replay_logs(list(args.logs), keep=args.show)
    for line in result.screen.lines():
        print(line)
    for p, rep in zip(result.paths, result.reports, strict=True):
        if rep.messages:
            print(f"{p}: {rep.summary()}")
    for e in result.errors:
        print(f"error: {e}")
    if result.undecodable > 10:
        print(f"error: {result.undecodable} records in all do not decode")
    for d in result.diffs:
        fields = ", ".join(f"{k}: log {a!r} != now {b!r}" for k, (a, b) in d.fields.items())
        where = " [inside a run of records the recorder dropped]" if d.in_drop_run else ""
        print(f"  {d.stamp_ns} {d.drone_id}: {fields}{where}")
    same = result.decisions - result.n_diff
    if result.decisions == 0:
        print(
            f"NO-EVIDENCE: nothing replayed ({len(result.paths)} of {len(args.logs)} paths "
            "read as MCAP, no decision in them)"
        )
        return EXIT_NO_EVIDENCE
    inside = result.n_diff_in_drop_runs
    print(f"replayed {result.decisions} decisions: {same} identical, {result.n_diff} different"
          + (f" ({inside} of them inside runs of records the recorder dropped: the log lacks "
             "inputs they were decided on)" if inside else ""))  # fmt: skip
    code, why = exit_reason(result)
    if code:
        print(f"fleetsafe replay: exit {code}: {why}", file=sys.stderr)
    return code


def exit_reason(result: ReplayResult) -> tuple[int, str]:
    """The exit status and, when it is not 0, the reason, said on stderr."""
    if result.errors:
        return 2, f"the log cannot be replayed as recorded ({len(result.errors)} error(s) above)"
    if result.decisions == 0:
        return EXIT_NO_EVIDENCE, "no decisions in the log: nothing to compare"
    if result.n_diff:
        return 1, f"{result.n_diff} of {result.decisions} decisions differ from the log"
    return 0, ""
