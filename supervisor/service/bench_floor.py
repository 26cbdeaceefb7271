"""`fleetsafe bench floor`: the CPU floor of a Python safety supervisor on zenoh, in one run.

Issue 20's target is CPU per served command (decision process + writer) at most 2x a bare relay's
CPU per relayed message. This bench asks whether any supervisor built on zenoh-python can meet
it: it runs `floor_probe.py` (by its path, so the measuring processes import nothing of
fleetsafe) as four processes on loopback, a sender (N drones x 50 Hz commands + 10 Hz poses,
string-key puts), a receiver, and a middle process: first the bare relay, then `minimal`, the
least a supervisor must do (parse and validate every input, newest pose and command per drone,
staleness checks, a speed cap, clamp, encode, put, and every input and decision handed to a
writer process that hash-chains and compresses them). Per row: what was answered, p50/p99,
the middle's CPU per command it handled (os.times, all threads, over the measured window), the
writer's, and, per size and round, the ratio (minimal + writer) / relay. Variants:

- `relay`, `minimal`: declared publishers and declared input key expressions (what fleetsafe
  and its bench relay do), RingChannels drained by one loop thread, a writer frame per loop pass;
- `+str`: `Session.put` with string keys; `+cb`: direct callbacks into a deque instead of rings;
- `+item`: one writer frame per record; `+10ms`: a frame every 10 ms; `+norec`: no writer;
- `+framechain`: the writer chains one link per frame instead of one per record;
- `+native`: inputs decoded by msgspec's typed schemas (in C) instead of json and Python checks;
- `+rx`, `+parse`: the minimal stops after receiving, or after parsing and validating, and
  republishes the command unchanged (the steps between the relay and the minimal).

The comparison itself is `floor_compare.py`, which also runs by its path without fleetsafe
(its docstring says how). Figures only; nothing here is asserted in a test.
"""

from __future__ import annotations

import argparse

from supervisor.arguments import comma_list, number_in
from supervisor.service import floor_compare

PROBE, WRITER = floor_compare.PROBE, floor_compare.WRITER


def add_arguments(parser: argparse.ArgumentParser) -> None:
    floor_compare.add_arguments(parser, number_in, comma_list)


def run(args: argparse.Namespace) -> int:
    return floor_compare.run(args)
