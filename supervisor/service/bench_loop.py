"""`fleetsafe bench loop`: the decision loop's CPU per served command, by commands per iteration.

In process and without zenoh: a `Supervisor` for N JSON drones (the fleet config a user writes:
every field its default, one camera) on a transport whose publishers only count, stepped by
hand with a manual clock. Each iteration finds K commands (and a pose for every fifth) in its
inbox, as the ring drain leaves them; a detector frame arrives at 10 Hz of the manual clock.
The figure is `Supervisor.step`'s CPU time (this process, every thread: with `--record` that
includes the recorder's sender thread; the writer process is measured apart) per served
command, best of `--repeat`.

Why: under `fleetsafe run` an iteration serves whatever arrived since the last, so a lightly
loaded supervisor serves a few commands per iteration and pays the iteration's fixed cost
(the core's decision for the rows, the batch's columns, the sink) for each; the end-to-end
bench shows it only as a higher CPU per command at small fleets. This bench separates the
fixed cost per iteration from the cost per command (a least-squares line through the batch
sizes), the planning figures for where the work goes.

Baseline, in the same run: the least a JSON relay with validation does per command (parse the
command and a fifth of a pose with `json.loads`, format a reply with `json.dumps`); `×floor`
is the loop's CPU per command over it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from supervisor.arguments import Flatten, comma_list, number_in
from supervisor.core.clock import ManualClock
from supervisor.service.config import FleetConfig, parse_config
from supervisor.service.proc_cpu import ProcessCpu
from supervisor.service.sink import DecisionSink
from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import InMemoryTransport, Put

T0_NS = 1_800_000_000_000_000_000
STEP_NS = 2_000_000  # the manual clock's advance per iteration
DETECTOR_PERIOD_NS = 100_000_000


class _CountingTransport(InMemoryTransport):
    """Publishers that count and drop: no subscriber matching, which the in-memory bus would
    do per message and a zenoh put does not."""

    def __init__(self) -> None:
        super().__init__()
        self.published = 0

    def _count(self, payload: bytes) -> None:
        self.published += 1

    def publisher(self, key: str, cdr: bool = False) -> Put:
        return self._count


def fleet_config(n: int, record_dir: Path | None) -> FleetConfig:
    data: dict[str, Any] = {
        "supervisor_id": "bench-loop",
        "drones": [{"id": f"b{i}"} for i in range(n)],
        "sources": [{"id": "bench-cam", "timeout_s": 0.5}],
    }
    if record_dir is not None:
        data["recording"] = {"directory": str(record_dir)}
    return parse_config(data, "<bench loop>")


def _pose(i: int, t: int) -> bytes:
    return json.dumps({
        "stamp_ns": t, "position_m": [1.0 + 0.5 * (i % 40), 2.0 + 0.5 * (i // 40), 1.5],
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0], "velocity_mps": [0.1, 0.0, 0.0],
    }).encode()  # fmt: skip


def _command(t: int) -> bytes:
    return json.dumps({"stamp_ns": t, "velocity_mps": [0.5, 0.1, 0.0]}).encode()


def _detections(t: int) -> bytes:
    return json.dumps(
        {"stamp_ns": t, "persons": [{"id": "p1", "position_m": [5.0, 5.0, 0.0]}]}
    ).encode()


class _Rig:
    def __init__(self, n: int, sink: DecisionSink | None, config: FleetConfig) -> None:
        self.n = n
        self.clock = ManualClock(T0_NS)
        self.transport = _CountingTransport()
        self.sup = Supervisor(config, self.transport, self.clock, sink)
        self.sup.connect()
        self.t = T0_NS
        self.next_drone = 0
        self.served = 0  # every served command, timed or not
        self.commands = [0] * n  # per drone
        self.next_detections_ns = T0_NS
        self.pose_keys = [f"fleetsafe/drone/b{i}/pose" for i in range(n)]
        self.cmd_keys = [f"fleetsafe/drone/b{i}/cmd_vel" for i in range(n)]

    def fill(self, k: int) -> None:
        """The inbox as the ring drain leaves it (`Transport.poll`: the poses' ring, then the
        commands'): the next K drones' commands, with a pose for each drone every fifth of its
        commands (50 Hz commands, 10 Hz poses) before them."""
        self.t += STEP_NS
        t = self.t
        self.clock.set(t)
        push = self.sup.inbox.push
        if t >= self.next_detections_ns:
            self.next_detections_ns = t + DETECTOR_PERIOD_NS
            push("detections", "fleetsafe/detections/bench-cam", _detections(t))
        cmd = _command(t)
        rows = [(self.next_drone + m) % self.n for m in range(k)]
        for i in rows:
            if self.commands[i] % 5 == 0:
                push("pose", self.pose_keys[i], _pose(i, t))
        for i in rows:
            self.commands[i] += 1
            push("cmd_vel", self.cmd_keys[i], cmd)
        self.next_drone = (self.next_drone + k) % self.n

    def cpu_per_command_us(self, k: int, commands: int) -> float:
        """CPU µs per served command over iterations of K commands (inbox filled untimed)."""
        cpu_s, served = 0.0, 0
        while served < commands:
            self.fill(k)
            c0 = time.process_time()
            rows = self.sup.step(False)
            cpu_s += time.process_time() - c0
            served += len(rows)
        self.served += served
        return cpu_s / max(served, 1) * 1e6


def floor_us(commands: int) -> float:
    """The baseline: json.loads of each command and of a fifth of a pose, json.dumps of a
    reply, per command (µs of CPU)."""
    t = T0_NS
    cmd, pose = _command(t), _pose(1, t)
    reply = {"drone_id": "b1", "stamp_ns": t, "velocity_mps": [0.5, 0.1, 0.0], "cap_mps": 1.0}
    c0 = time.process_time()
    for m in range(commands):
        json.loads(cmd)
        if m % 5 == 0:
            json.loads(pose)
        json.dumps(reply).encode()
    return (time.process_time() - c0) / commands * 1e6


def fixed_and_marginal(batches: Iterable[int], us_per_cmd: Iterable[float]) -> tuple[float, float]:
    """Least squares of CPU per iteration (k × µs per command) = fixed + k × marginal."""
    k = np.asarray(list(batches), dtype=float)
    per_step = k * np.asarray(list(us_per_cmd), dtype=float)
    if len(k) < 2:
        return float("nan"), float(per_step[0] / k[0]) if len(k) else float("nan")
    marginal, fixed = np.polyfit(k, per_step, 1)
    return float(fixed), float(marginal)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drones", type=number_in(1, 100_000, integer=True), default=100,
                        help="fleet size")  # fmt: skip
    parser.add_argument(
        "--batches", type=comma_list(number_in(1, 100_000, integer=True)), nargs="+",
        action=Flatten, help="commands per iteration, comma-separated, each at most --drones "
        "(default: 1,3,10,30,100 and the fleet)",
    )  # fmt: skip
    parser.add_argument(
        "--commands", type=number_in(10, 10_000_000, integer=True), default=3000,
        help="served commands measured per batch size and repeat",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=5,
        help="measurements per batch size; the least CPU is printed",
    )  # fmt: skip
    parser.add_argument(
        "--record", action="store_true",
        help="with the recorder as `fleetsafe run` has it (its writer a process of its own)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    n = int(args.drones)
    batches = [
        int(b) for b in args.batches or sorted({b for b in (1, 3, 10, 30, 100) if b <= n} | {n})
    ]
    bad = [b for b in batches if not 1 <= b <= n]
    if bad:
        print(f"fleetsafe bench loop: --batches {bad}: each must be 1..{n} (--drones)",
              file=sys.stderr)  # fmt: skip
        return 2
    with tempfile.TemporaryDirectory(prefix="fleetsafe-bench-loop-") as tmp:
        record_dir = Path(tmp) / "logs" if args.record else None
        config = fleet_config(n, record_dir)
        sink = None
        if record_dir is not None:  # as `fleetsafe run --record DIR` opens it
            from supervisor.recording.service_hook import open_sink

            sink = open_sink(config)
        rig = _Rig(n, sink, config)
        writer = ProcessCpu(os.getpid())  # its children: the recorder's writer process
        print(
            f"fleetsafe bench loop: Supervisor.step in process, {n} JSON drones, one camera, "
            f"no zenoh (publishers only count); recording {'on' if sink else 'off'}; "
            f"CPU per served command, best of {args.repeat} x {args.commands} commands"
        )
        print(f"{'batch':>5} {'µs/cmd':>8} {'µs/step':>8} {'floor':>6} {'×floor':>6}"
              + (f" {'writer µs/cmd':>13}" if sink else ""))  # fmt: skip
        rig.cpu_per_command_us(n, max(args.commands, 5 * n))  # warm-up: every drone posed
        figures = []
        for k in batches:
            w0, s0 = writer.sample().children_s, rig.served
            us = min(rig.cpu_per_command_us(k, args.commands) for _ in range(args.repeat))
            if sink is not None:
                sink.flush()  # what these iterations handed the writer, written
            w_us = (writer.sample().children_s - w0) / max(rig.served - s0, 1) * 1e6
            base = min(floor_us(args.commands) for _ in range(args.repeat))
            figures.append(us)
            print(f"{k:>5} {us:>8.1f} {us * k:>8.1f} {base:>6.1f} {us / base:>6.1f}"
                  + (f" {w_us:>13.1f}" if sink else ""))  # fmt: skip
        fixed, marginal = fixed_and_marginal(batches, figures)
        print(
            f"per iteration ≈ {fixed:.0f} µs fixed + {marginal:.1f} µs per command "
            f"(least squares over the batch sizes; published {rig.transport.published})"
        )
        if sink is not None:
            sink.close()
    return 0
