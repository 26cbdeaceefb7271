"""`fleetsafe bench record`: recording overhead on supervisor throughput, and log size.

The supervisor loop is replayed as fast as it goes: each tick applies its inputs to the state,
calls `decide` and tells the sink, exactly as the service does. The same precomputed input
stream runs with the `NullSink` and with the `Recorder` (writing zstd MCAP to a temp dir, its
writer in a process of its own as in `fleetsafe run`, or with `--writer thread` on a thread),
alternately; the ratio of their rates is the overhead. The writer's drain
time at close is reported separately, with its sustained record rate, and log size per
drone-hour follows from the file size over the log time recorded (50 Hz poses, commands and
decisions, 10 Hz detections). The writer's CPU per decision row is measured for each decision
record format (`--decision-records`, both by default, interleaved): the writer process's own
CPU time (utime + stime, from its rusage once it has been waited for at close).
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

from replay.recompute import apply_input
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.arguments import number_in
from supervisor.core.clock import ManualClock
from supervisor.core.engine import decide
from supervisor.recording.config import DecisionRecords, RecorderConfig
from supervisor.recording.recorder import Recorder
from supervisor.service.sink import NullSink

START_NS = 1_765_500_000_000_000_000


class _Capture(NullSink):
    def __init__(self) -> None:
        self.ticks: list[tuple[int, list[tuple[str, str, int, Any]]]] = []
        self._cur: list[tuple[str, str, int, Any]] = []

    def on_input(self, kind: Any, key: str, recv_ns: int, value: Any) -> None:
        self._cur.append((kind, key, recv_ns, value))

    def on_decisions(self, batch: Any, drone_indices: Any, reasons: Any = None) -> None:
        self.ticks.append((batch.now_ns, self._cur))
        self._cur = []


def _stream(drones: int, ticks: int) -> tuple[SyntheticFleet, list[Any]]:
    fleet = SyntheticFleet(ScenarioSpec(n_drones=drones, faults=False), START_NS)
    cap = _Capture()
    for k in range(ticks):
        fleet.step(cap, START_NS + k * 20_000_000)
    return fleet, cap.ticks


def _loop(fleet: SyntheticFleet, ticks: list[Any], sink: Any) -> float:
    """The service's loop body per tick; returns seconds."""
    from replay.logsession import Core
    from supervisor.core.state import DetectionState, FleetState

    core = Core(
        fleet.model,
        FleetState(fleet.ids, [0] * len(fleet.ids)),
        DetectionState(list(fleet.detections.sources[:1])),
        fleet.timeouts,
        None,
    )
    rows = range(len(fleet.ids))
    t0 = time.perf_counter()
    for now_ns, inputs in ticks:
        for kind, key, recv_ns, value in inputs:
            apply_input(core, kind, recv_ns, value)
            sink.on_input(kind, key, recv_ns, value)
        batch = decide(
            core.model, core.fleet, core.detections.snapshot(now_ns), now_ns, core.timeouts
        )
        sink.on_decisions(batch, rows)
    return time.perf_counter() - t0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--drones", type=number_in(1, 10_000, integer=True), default=20, help="fleet size"
    )
    parser.add_argument(
        "--seconds",
        type=number_in(0.0, 3600.0, low_open=True),
        default=30.0,
        help="log time per run (50 Hz)",
    )
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=3, help="runs; best is kept"
    )
    parser.add_argument(
        "--writer",
        choices=["process", "thread"],
        default="process",
        help="where the recorder's writer runs (default process, as `fleetsafe run` does)",
    )
    parser.add_argument(
        "--decision-records",
        choices=["per_batch", "per_drone", "both"],
        default="both",
        help="log format(s) of the decisions, run alternately (default both; the service "
        "writes per_batch)",
    )


def _children_cpu_s() -> float:
    """CPU seconds of the child processes waited for so far (a closed recorder's writer)."""
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return c.ru_utime + c.ru_stime


def run(args: argparse.Namespace) -> int:
    n_ticks = round(args.seconds * 50)
    fleet, ticks = _stream(args.drones, n_ticks)
    n_inputs = sum(len(i) for _, i in ticks)
    best_null, best_rec, drain, size, written, dropped = 1e9, 1e9, 0.0, 0, 0, 0
    formats: list[DecisionRecords] = (
        ["per_batch", "per_drone"] if args.decision_records == "both" else [args.decision_records]
    )
    writer_cpu: dict[str, list[float]] = {f: [] for f in formats}
    records: dict[str, int] = {}
    decisions = n_ticks * args.drones
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            best_null = min(best_null, _loop(fleet, ticks, NullSink()))
            for fmt in formats:  # interleaved, so both see the same machine
                cfg = RecorderConfig(
                    directory=Path(tmp) / f"run{r}-{fmt}",
                    queue_max_records=n_inputs + n_ticks + 16,
                    decision_records=fmt,
                )
                cpu0, thread0 = _children_cpu_s(), time.process_time()
                rec = Recorder(
                    cfg, fleet.session_info(), clock=ManualClock(START_NS), placement=args.writer
                )
                t_loop = _loop(fleet, ticks, rec)
                t0 = time.perf_counter()
                rec.close()
                t_drain = time.perf_counter() - t0
                # the writer's CPU: its process's, or (a thread) this process's, loop included
                cpu = (
                    _children_cpu_s() - cpu0
                    if args.writer == "process"
                    else time.process_time() - thread0
                )
                writer_cpu[fmt].append(cpu / decisions * 1e6)
                st = rec.stats()
                records[fmt] = st.records_written
                if fmt == formats[0] and t_loop < best_rec:
                    best_rec, drain = t_loop, t_drain
                    size = sum(f.stat().st_size for f in st.files)
                    written, dropped = st.records_written, st.dropped
    drone_hours = args.drones * args.seconds / 3600.0
    print(
        f"{args.drones} drones, {args.seconds:g} s of 50 Hz log time "
        f"({n_ticks} ticks, {decisions} decisions, {n_inputs} inputs), best of {args.repeat}, "
        f"writer in a {args.writer}"
    )
    print(f"  loop without recording: {decisions / best_null:10.0f} decisions/s")
    print(
        f"  loop with recording:    {decisions / best_rec:10.0f} decisions/s "
        f"(+ {drain:.2f} s writer drain at close)"
    )
    print(f"  throughput ratio with/without recording: {best_null / best_rec:.3f}")
    print(
        f"  writer sustained: {written / (best_rec + drain):.0f} records/s; "
        f"needed at 50 Hz real time: {written / args.seconds:.0f} records/s; dropped {dropped}"
    )
    print(f"  log size: {size / 1e6:.2f} MB = {size / drone_hours / 1e6:.1f} MB per drone-hour")
    where = "its process" if args.writer == "process" else "this process, loop included"
    for fmt in formats:
        runs = sorted(writer_cpu[fmt])
        print(
            f"  writer CPU ({where}), decisions {fmt}: best {runs[0]:.1f} µs per decision row, "
            f"median {runs[len(runs) // 2]:.1f} ({records[fmt]} records)"
        )
    if len(formats) == 2:
        a, b = (min(writer_cpu[f]) for f in formats)
        print(f"  writer CPU per_batch / per_drone (best): {a / b:.2f}")
    return 0
