"""`fleetsafe view LOG... [-o out.rrd | --serve]`: a rerun recording of a log.

The log is read once and sent in columns (`replay.rerun_columns`: one `send_columns` per entity
and component, not a log call per sample), with `--progress` on stderr for long logs. Paths
that are not MCAP logs are refused (exit 2).

Writes an .rrd (open it with `rerun out.rrd`), or serves it live to a rerun viewer over gRPC
(`--serve`; connect with `rerun --connect`, or open the web viewer with `--web`).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rerun as rr

from replay.audit.cli import Progress
from replay.decode import InputValue
from replay.evidence import refuse_or_report
from replay.logsession import Core
from replay.reader import LogMessage, LogReader, ReadReport
from replay.recompute import LogReplay, Recomputed, Visitor
from replay.rerun_columns import ColumnScene
from replay.rerun_scene import RerunScene
from supervisor.arguments import mcap_file, output_file
from supervisor.core.inputs import Detections, Pose


class _ViewVisitor(Visitor):
    def __init__(
        self, rec: rr.RecordingStream, progress: Callable[[int, int], None] | None = None
    ) -> None:
        self.rec = rec
        self.scene: ColumnScene | None = None
        self.counts = {"poses": 0, "detections": 0, "decisions": 0}
        self.progress = progress
        self.total_bytes = 0
        self._done_bytes = 0
        self._reader: LogReader | None = None

    def on_file(self, path: Path, reader: LogReader) -> None:
        self._reader = reader

    def on_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        if self.progress is not None and self._reader is not None:
            self.progress(self._done_bytes + self._reader.chunk_offset_bytes, self.total_bytes)

    def on_file_end(self, path: Path, report: ReadReport) -> None:
        self._done_bytes += report.size_bytes

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        if self.scene is None:
            model = core.model if core is not None else None
            statics = RerunScene(self.rec, model)  # the hall's zones, and S(v_max)
            self.scene = ColumnScene(self.rec, model, statics.radius_m)

    def on_input(self, kind: str, recv_ns: int, value: InputValue, core: Core) -> None:
        if self.scene is None:
            return
        if type(value) is Pose:
            self.scene.on_pose(recv_ns, value)
            self.counts["poses"] += 1
        elif type(value) is Detections:
            self.scene.on_detections(recv_ns, value)
            self.counts["detections"] += 1

    def on_decision(self, logged: Any, rec: Recomputed | None, core: Core | None) -> None:
        if self.scene is None:
            return
        v = logged.limited_velocity_mps
        out = math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)
        self.scene.on_decision(
            logged.stamp_ns, logged.drone_id, logged.cap_mps, out, logged.nearest_distance_m
        )
        self.counts["decisions"] += 1


def view(
    paths: list[Path],
    rec: rr.RecordingStream,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, int]:
    """Send the logs' view to `rec` in columns; `progress(bytes read, bytes in all)`."""
    visitor = _ViewVisitor(rec, progress)
    visitor.total_bytes = sum(Path(p).stat().st_size for p in paths)
    LogReplay(paths, redecide=False).run(visitor)
    if visitor.scene is not None:
        visitor.scene.flush()
    if progress is not None:
        progress(visitor.total_bytes, visitor.total_bytes)
    return visitor.counts


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs", nargs="+", type=mcap_file, metavar="LOG", help="MCAP files, in order"
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument(
        "-o", "--output", type=output_file, help="write this .rrd file (default: LOG.rrd)"
    )
    out.add_argument("--serve", action="store_true", help="serve over gRPC until interrupted")
    parser.add_argument("--web", action="store_true", help="with --serve: also host a web viewer")
    parser.add_argument(
        "--progress",
        choices=("auto", "on", "off"),
        default="auto",
        help="how much of the logs is read, on stderr about once a second (auto: when stderr "
        "is a terminal)",
    )


def run(args: argparse.Namespace) -> int:
    logs = refuse_or_report(args.logs, "view", sys.stderr)
    if logs is None:
        return 2
    rec = rr.RecordingStream("fleetsafe", recording_id=logs[0].stem)
    if args.serve:
        url = rr.serve_grpc(recording=rec)
        if args.web:
            rr.serve_web_viewer(connect_to=url, open_browser=False)
        print(f"serving on {url} (open it with: rerun {url}); Ctrl-C to stop", flush=True)
    else:
        out = args.output or output_file(str(logs[0].with_suffix(".rrd")))
        rec.save(str(out))
    show = args.progress == "on" or (args.progress == "auto" and sys.stderr.isatty())
    progress = Progress(verb="viewed") if show else None
    try:
        counts = view(logs, rec, progress)
    finally:
        if progress is not None:
            progress.end()
    rec.flush()
    if args.serve:
        with contextlib.suppress(KeyboardInterrupt):
            while True:  # a timeout: Ctrl-C may land on another thread (signals.wait_for_stop)
                time.sleep(0.2)
    else:
        print(f"wrote {out}: {counts}")
    rec.disconnect()
    return 0
