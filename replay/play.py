"""`fleetsafe play LOG... [--rate X]`: republish a log's inputs onto zenoh, for end-to-end
tests against a live supervisor.

Poses, commands and detection frames go out as JSON on the wire contract's keys
(`fleetsafe/drone/<id>/pose`, `.../cmd_vel`, `fleetsafe/detections/<source>`, encoded with
`supervisor.wire.json_codec`), paced by their log time divided by `--rate`. Stamps are moved to
the publishing clock (keeping each input's original stamp-to-arrival latency) unless
`--keep-stamps`: a live supervisor would otherwise find every replayed input stale. Rejected
inputs are not replayed (the log keeps why they were refused, not their payload), nor are the
inputs a run of records the recorder dropped took (a `RecorderResync` carries them after their
time, for replay's state). Drones that were bridged from ROS 2 are republished as JSON too.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replay.decode import InputValue, decoded_records, to_input
from replay.evidence import refuse_or_report
from supervisor import zenoh_session
from supervisor.arguments import endpoint, mcap_file, number_in
from supervisor.core.clock import Clock, SystemClock
from supervisor.core.inputs import Detections, Pose, VelocityCommand
from supervisor.recording import input_columns
from supervisor.wire import json_codec, keys

Put = Callable[[str, bytes], None]


@dataclass
class PlayStats:
    published: dict[str, int] = field(default_factory=dict)
    skipped: int = 0  # rejected inputs, which have no payload to replay
    undecodable: int = 0  # input records that do not decode with the log's schema
    log_span_s: float = 0.0
    wall_s: float = 0.0


def inputs(paths: list[Path], stats: PlayStats | None = None) -> Iterator[tuple[int, InputValue]]:
    """(recv_ns, value) of every logged input, in log order, across files; a record that does
    not decode with the log's schema is skipped (counted in `stats.undecodable`)."""

    def undecodable() -> None:
        if stats is not None:
            stats.undecodable += 1

    wanted = ("Pose", "VelocityCommand", "Detections", "Rejected", *input_columns.RUNS)
    for name, m in decoded_records(paths, wanted, undecodable):
        runs = input_columns.RUNS.get(name)
        if runs is not None:  # a run of poses or commands as columns: each in turn
            try:
                run = runs[0](m)
            except input_columns.ColumnsError:
                undecodable()
                continue
            for _, recv_ns, value in run:
                yield recv_ns, value
            continue
        inp = to_input(name, m)
        if inp is not None:
            yield inp[1], inp[2]


def wire_message(value: InputValue, stamp_ns: int) -> tuple[str, bytes] | None:
    if isinstance(value, Pose):
        return keys.pose(value.drone_id), json_codec.encode_pose(
            dataclasses.replace(value, stamp_ns=stamp_ns)
        )
    if isinstance(value, VelocityCommand):
        return keys.cmd_vel(value.drone_id), json_codec.encode_command(
            dataclasses.replace(value, stamp_ns=stamp_ns)
        )
    if isinstance(value, Detections):
        return keys.detections(value.source_id), json_codec.encode_detections(
            dataclasses.replace(value, stamp_ns=stamp_ns)
        )
    return None


def play(
    paths: list[Path],
    put: Put,
    rate: float = 1.0,
    clock: Clock | None = None,
    monotonic_s: Callable[[], float] = time.monotonic,
    sleep_s: Callable[[float], None] = time.sleep,
    keep_stamps: bool = False,
) -> PlayStats:
    if not rate > 0:
        raise ValueError("rate must be > 0")
    clock = clock or SystemClock()
    stats = PlayStats()
    t0_log: int | None = None
    t0_wall = monotonic_s()
    last = 0
    for recv_ns, value in inputs(paths, stats):
        if t0_log is None:
            t0_log = recv_ns
        last = recv_ns
        due = t0_wall + (recv_ns - t0_log) / 1e9 / rate
        wait = due - monotonic_s()
        if wait > 0:
            sleep_s(wait)
        stamp = getattr(value, "stamp_ns", recv_ns)
        if not keep_stamps:
            stamp = clock.now_ns() - max(0, recv_ns - stamp)
        out = wire_message(value, stamp)
        if out is None:
            stats.skipped += 1
            continue
        put(*out)
        kind = out[0].rsplit("/", 1)[-1] if "/drone/" in out[0] else "detections"
        stats.published[kind] = stats.published.get(kind, 0) + 1
    stats.log_span_s = 0.0 if t0_log is None else (last - t0_log) / 1e9
    stats.wall_s = monotonic_s() - t0_wall
    return stats


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs", nargs="+", type=mcap_file, metavar="LOG", help="MCAP files, in order"
    )
    parser.add_argument(
        "--rate",
        type=number_in(0.0, 1000.0, low_open=True),
        default=1.0,
        help="speed-up over log time",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        type=endpoint,
        help="zenoh endpoint to connect to (e.g. tcp/127.0.0.1:7447); repeatable",
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        type=endpoint,
        help="zenoh endpoint to listen on; repeatable",
    )
    parser.add_argument(
        "--mode", choices=["peer", "client"], default="peer", help="zenoh session mode"
    )
    parser.add_argument(
        "--keep-stamps",
        action="store_true",
        help="publish the logged stamps instead of moving them to now",
    )


def open_session(mode: str, connect: list[str], listen: list[str]) -> Any:
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh_session.open_session(conf)


def run(args: argparse.Namespace) -> int:
    import zenoh

    logs = refuse_or_report(args.logs, "play", sys.stderr)
    if logs is None:
        return 2
    session = open_session(args.mode, args.connect, args.listen)
    pubs: dict[str, zenoh.Publisher] = {}

    def put(key: str, payload: bytes) -> None:
        pub = pubs.get(key)
        if pub is None:
            pub = session.declare_publisher(key, encoding=zenoh.Encoding.APPLICATION_JSON)
            pubs[key] = pub
        pub.put(payload)

    try:
        stats = play(logs, put, args.rate, keep_stamps=args.keep_stamps)
    finally:
        for p in pubs.values():
            p.undeclare()
        session.close()
    total = sum(stats.published.values())
    print(
        f"published {total} inputs ({stats.published}), skipped {stats.skipped} rejected"
        f"{f' and {stats.undecodable} undecodable' if stats.undecodable else ''}; "
        f"{stats.log_span_s:.2f} s of log in {stats.wall_s:.2f} s (x{args.rate:g})"
    )
    return 0
