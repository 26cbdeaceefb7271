"""`fleetsafe view LOG... [-o out.rrd | --serve]`: a rerun recording of a log.

Writes an .rrd (open it with `rerun out.rrd`), or serves it live to a rerun viewer over gRPC
(`--serve`; connect with `rerun --connect`, or open the web viewer with `--web`).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import threading
from pathlib import Path
from typing import Any

import rerun as rr

from replay.decode import InputValue
from replay.logsession import Core
from replay.reader import LogMessage
from replay.recompute import LogReplay, Recomputed, Visitor
from replay.rerun_scene import RerunScene
from supervisor.arguments import mcap_file, output_file
from supervisor.core.inputs import Detections, Pose


class _ViewVisitor(Visitor):
    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.scene: RerunScene | None = None
        self.counts = {"poses": 0, "detections": 0, "decisions": 0}

    def on_session(self, session: Any, core: Core | None, error: str | None) -> None:
        if self.scene is None:
            self.scene = RerunScene(self.rec, core.model if core is not None else None)

    def on_input(self, kind: str, recv_ns: int, value: InputValue, core: Core) -> None:
        if self.scene is None:
            return
        if isinstance(value, Pose):
            self.scene.on_pose(recv_ns, value)
            self.counts["poses"] += 1
        elif isinstance(value, Detections):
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

    def on_message(self, msg: LogMessage, decoded: Any) -> None:
        return None


def view(paths: list[Path], rec: rr.RecordingStream) -> dict[str, int]:
    visitor = _ViewVisitor(rec)
    LogReplay(paths, redecide=False).run(visitor)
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


def run(args: argparse.Namespace) -> int:
    rec = rr.RecordingStream("fleetsafe", recording_id=sorted(args.logs)[0].stem)
    if args.serve:
        url = rr.serve_grpc(recording=rec)
        if args.web:
            rr.serve_web_viewer(connect_to=url, open_browser=False)
        print(f"serving on {url} (open it with: rerun {url}); Ctrl-C to stop", flush=True)
    else:
        out = args.output or output_file(str(Path(sorted(args.logs)[0]).with_suffix(".rrd")))
        rec.save(str(out))
    counts = view(sorted(args.logs), rec)
    rec.flush()
    if args.serve:
        with contextlib.suppress(KeyboardInterrupt):
            threading.Event().wait()
    else:
        print(f"wrote {out}: {counts}")
    rec.disconnect()
    return 0
