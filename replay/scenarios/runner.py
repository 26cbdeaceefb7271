"""Run a scenario: its situation into a `DecisionSeries`, then every expectation on it.

A generated situation runs in-process (`simulate.run_generated`); recorded logs are re-decided
through today's core with the scenario's policy, airframes and regions in place of the logged
ones (`replay.whatif`), or judged as logged. A scenario with an `audit_verdict` expectation
always writes its log (to a temporary folder unless `record_dir` is given).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from profiles.models import Policy
from replay.recompute import LogReplay
from replay.scenarios import model as m
from replay.scenarios.expectations import Context, Outcome, evaluate
from replay.scenarios.loading import Resolved, ScenarioError, load_resolved, resolve
from replay.scenarios.series import DecisionSeries, DroneSeries, SeriesBuilder, drone_series
from replay.scenarios.simulate import run_generated
from replay.whatif import Overrides, Row, WhatIfPass


@dataclass
class ScenarioResult:
    name: str
    origin: str
    outcomes: list[Outcome]
    series: DecisionSeries
    logs: list[Path] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.outcomes)

    def drone(self, drone_id: str) -> DroneSeries:
        """One drone's decision series (times, caps, outputs, bindings, positions)."""
        return drone_series(self.series, drone_id)

    def assert_passed(self) -> None:
        """Raise AssertionError naming every failed check (which drone, when, value against
        threshold)."""
        failed = [o.message for o in self.outcomes if not o.passed]
        if failed:
            raise AssertionError(f"scenario {self.name}: " + "; ".join(failed))


def _overrides(res: Resolved) -> Overrides:
    p = res.policy
    policy = p if isinstance(p, Policy) or p is None else p.model  # inline, or loaded from file
    return Overrides(
        policy=policy,
        airframes={k: v.model for k, v in res.airframes.items() if k in res.scenario.airframes},
        regions=res.regions.model if res.regions is not None else None,
    )


def series_from_logs(res: Resolved) -> DecisionSeries:
    """The decisions of the scenario's logs: re-decided under its overrides, or as logged."""
    sc = res.scenario
    assert sc.log is not None
    paths = [res.path(p) for p in sc.log.paths]
    for p in paths:
        if not p.is_file():
            raise ScenarioError(f"{res.origin}: log.paths: {p}: no such file")
    logged = sc.log.decisions == "logged"
    pending: list[Row] = []  # the rows of the batch in progress (logged together)
    built: list[SeriesBuilder] = []

    def builder() -> SeriesBuilder:
        if not built:
            assert v.first is not None  # a decision comes after its session
            model = v.first[0] if logged else v.first[1]
            start = int(pending[0].logged.stamp_ns) if pending else 0
            built.append(
                SeriesBuilder(
                    model,
                    v.first[2],
                    tuple(v.sources.values()),
                    (),
                    start,
                    sc.watchdog_hz,
                    keep_fields=True,
                )
            )
        for s in v.sources.values():
            built[0].add_source(s)
        return built[0]

    def flush() -> None:
        if not pending:
            return
        b = builder()
        if logged:
            for r in pending:
                b.add_logged(r.logged, r.airframe_before, r.position_m)
        else:
            first = pending[0]
            rows = sorted(pending, key=lambda r: r.i)
            if first.batch is not None and len(rows) == len(first.batch):
                b.add_batch(
                    first.batch, [r.airframe_after for r in rows], [r.position_m for r in rows]
                )
        pending.clear()

    def on_row(r: Row) -> None:
        pending.append(r)

    def on_instant(now_ns: int, fresh: dict[str, int]) -> None:
        flush()
        instants.append((now_ns, fresh))

    instants: list[tuple[int, dict[str, int]]] = []
    v = WhatIfPass(Overrides() if logged else _overrides(res), on_row)
    v.on_instant = on_instant
    LogReplay(paths).run(v)
    flush()
    if v.errors:
        raise ScenarioError(f"{res.origin}: log.paths: {'; '.join(v.errors)}")
    if not built:
        raise ScenarioError(f"{res.origin}: log.paths: no decision in {[str(p) for p in paths]}")
    b = built[0]
    instants.sort(key=lambda x: x[0])  # several supervisors' logs are read one after another
    b.series.start_ns = instants[0][0] if instants else 0
    for now_ns, fresh in instants:
        b.instant(now_ns, fresh)
    return b.finish()


def run_resolved(res: Resolved, record_dir: Path | None = None) -> ScenarioResult:
    import time

    sc = res.scenario
    t0 = time.perf_counter()
    wants_log = any(isinstance(e, m.AuditVerdict) for e in sc.expect)
    tmp: tempfile.TemporaryDirectory[str] | None = None
    logs: list[Path] = []
    try:
        if sc.log is not None:
            series = series_from_logs(res)
            logs = [res.path(p) for p in sc.log.paths]
        else:
            if record_dir is None and wants_log:
                tmp = tempfile.TemporaryDirectory(prefix="fleetsafe-scenario-")
                record_dir = Path(tmp.name)
            out = run_generated(res, record_dir)
            series, logs = out.series, out.logs
        ctx = Context(res.base, tuple(logs))
        outcomes = [evaluate(series, e, ctx) for e in sc.expect]
    finally:
        if tmp is not None:
            tmp.cleanup()
            logs = []
    return ScenarioResult(sc.name, res.origin, outcomes, series, logs, time.perf_counter() - t0)


def run_file(path: str | Path, record_dir: Path | None = None) -> ScenarioResult:
    return run_resolved(load_resolved(path), record_dir)


def run_scenario(
    scenario: m.Scenario, base: Path | None = None, record_dir: Path | None = None
) -> ScenarioResult:
    return run_resolved(resolve(scenario, "<api>", base), record_dir)
