"""`fleetsafe bench view`: how long `fleetsafe view` takes against the log's own duration.

Records a synthetic fleet's log (`replay.scenario`, default 20 drones for 60 s at 50 Hz),
writes its rerun recording to an .rrd file the way `fleetsafe view -o` does, and prints the
wall and CPU time against the log's duration (target: <= 0.5 of it). For the same run's
baseline it also views a short log both ways: in columns (`replay.rerun_columns`, what `view`
does) and with one rerun log call per sample (`replay.rerun_scene`, the live sink's path and
what `view` did before), per sample.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import rerun as rr

from replay.recompute import LogReplay, Visitor
from replay.rerun_scene import RerunScene
from replay.scenario import ScenarioSpec, record_scenario
from replay.view import view
from supervisor.arguments import mcap_file, number_in
from supervisor.core.inputs import Detections, Pose

START_NS = 1_765_600_000_000_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--drones", type=number_in(1, 10_000, integer=True), default=20,
        help="drones in the synthetic log",
    )  # fmt: skip
    parser.add_argument(
        "--seconds", type=number_in(0.0, 3600.0, low_open=True), default=60.0,
        help="log duration",
    )  # fmt: skip
    parser.add_argument("--log", type=mcap_file, help="view this log instead of a synthetic one")
    parser.add_argument(
        "--baseline-seconds", type=number_in(0.0, 3600.0, low_open=True), default=2.0,
        help="short log for the per-call baseline",
    )  # fmt: skip


def _view_bulk(path: Path, out: Path) -> tuple[float, float, dict[str, int]]:
    rec = rr.RecordingStream("fleetsafe-bench", recording_id=path.stem)
    rec.save(str(out))
    t0, c0 = time.perf_counter(), time.process_time()
    counts = view([path], rec)
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0, time.process_time() - c0, counts


class _PerCall(Visitor):
    """The earlier view: one rerun call per pose, frame and decision."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.scene: RerunScene | None = None

    def on_session(self, session: Any, core: Any, error: str | None) -> None:
        if self.scene is None:
            self.scene = RerunScene(self.rec, core.model if core is not None else None)

    def on_input(self, kind: str, recv_ns: int, value: Any, core: Any) -> None:
        if self.scene is not None and type(value) is Pose:
            self.scene.on_pose(recv_ns, value)
        elif self.scene is not None and type(value) is Detections:
            self.scene.on_detections(recv_ns, value)

    def on_decision(self, logged: Any, rec: Any, core: Any) -> None:
        if self.scene is not None:
            v = logged.limited_velocity_mps
            out = (v.x * v.x + v.y * v.y + v.z * v.z) ** 0.5
            self.scene.on_decision(
                logged.stamp_ns, logged.drone_id, logged.cap_mps, out, logged.nearest_distance_m
            )


def _view_per_call(path: Path, out: Path) -> float:
    rec = rr.RecordingStream("fleetsafe-bench", recording_id=path.stem)
    rec.save(str(out))
    c0 = time.process_time()
    LogReplay([path], redecide=False).run(_PerCall(rec))
    rec.flush()
    rec.disconnect()
    return time.process_time() - c0


def run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        spec = ScenarioSpec(n_drones=args.drones)
        if args.log is not None:
            log = args.log
        else:
            t0 = time.perf_counter()
            log = record_scenario(root / "long", spec, args.seconds, START_NS)
            print(
                f"recorded {args.drones} drones x {args.seconds:g} s at 50 Hz: "
                f"{log.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - t0:.1f} s"
            )
        wall, cpu, counts = _view_bulk(log, root / "long.rrd")
        samples = sum(counts.values())
        span_s = args.seconds
        if args.log is not None:
            from replay.reader import LogReader

            with open(log, "rb") as f:
                r = LogReader(f)
                for _ in r.chunks():
                    pass
            first, last = r.report.first_log_time_ns or 0, r.report.last_log_time_ns or 0
            span_s = (last - first) / 1e9
        load = os.getloadavg()[0]
        print(f"view of a {span_s:.1f} s log ({counts}), load average {load:.1f}:")
        print(
            f"  columns (fleetsafe view):  wall {wall:.2f} s = {wall / span_s:.3f} x the log's "
            f"duration (target <= 0.5); CPU {cpu:.2f} s = {cpu / span_s:.3f} x; "
            f"{cpu / samples * 1e6:.1f} us CPU/sample"
        )
        if load > (os.cpu_count() or 1):
            print(
                f"  (load {load:.1f} on {os.cpu_count()} cores: the wall time waits for a CPU; "
                "the CPU time is what viewing costs)"
            )
        short = record_scenario(root / "short", spec, args.baseline_seconds, START_NS)
        _, b_cpu, b_counts = _view_bulk(short, root / "short.rrd")
        p_cpu = _view_per_call(short, root / "short_calls.rrd")
        n = sum(b_counts.values())
        print(
            f"  baseline, {args.baseline_seconds:g} s of the same fleet ({n} samples), CPU: "
            f"columns {b_cpu / n * 1e6:.1f} us/sample, one log call per sample "
            f"{p_cpu / n * 1e6:.1f} us/sample ({p_cpu / b_cpu:.1f}x)"
        )
    return 0
