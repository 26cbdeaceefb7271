"""A run of applied commands as one `Commands` record of columns, and back to its commands.

The per-command format (`command_records = "per_command"`) writes one `VelocityCommand` record
per applied command, on the drone's `/drone/<id>/cmd_vel` channel. The per-batch format (the
default) writes each run of consecutive commands (an iteration's, as the service applies
them: a run ends at any other record, so the log's order of application is kept) as one
`Commands` record on `/fleetsafe/commands`: the same fields, one packed column each.

It exists for the writer's cost (issue 20): at 50 Hz commands are four in five of a fleet's
records, and each cost the writer a protobuf message, an MCAP message record and a chain link.
What pays for it: `python -m supervisor.recording.bench_writer --drones 500 --batch 180
--stages` (figures in docs/recording.md, "Input and decision records").

What a reader sees is unchanged: `inputs` spells a record back into the commands the
per-command records would have given, value for value, and `record_of` into the very
`VelocityCommand` record bytes (the snapshot of a rotated file carries those).
tests/recording/test_command_columns.py holds the two formats equal.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain
from typing import Any

from supervisor.core.inputs import VelocityCommand, new_command
from supervisor.recording import encoding, schemas
from supervisor.recording.encoding import Record

COMMANDS_TOPIC = "/fleetsafe/commands"

# a packed "C" item (`transfer.pack_input`): (tag, key, recv_ns, drone_id, stamp_ns,
# velocity_mps, yaw_rate_rps)
Item = Sequence[Any]


class ColumnsError(ValueError):
    """A `Commands` record whose columns disagree in length."""


def encode(items: Sequence[Item]) -> Record:
    """The `Commands` record of a run of "C" items, in order; its log time the first's
    `recv_ns` (the writer keeps a channel's log time from going backwards). Each column is one
    `extend` from C (upb converts ints, bools and numpy scalars to doubles as `float` does):
    0.84 -> 0.43 µs a command against a `float()` per value (timeit, runs of 180)."""
    _, key, recv_ns, drone_id, stamp_ns, velocity_mps, yaw_rate_rps = zip(*items, strict=True)
    m = schemas.CommandsMsg()
    m.recv_ns.extend(recv_ns)
    m.stamp_ns.extend(stamp_ns)
    m.drone_id.extend(drone_id)
    m.key.extend(key)
    m.velocity_mps.extend(chain.from_iterable(velocity_mps))
    m.yaw_rate_rps.extend(yaw_rate_rps)
    _checked(m)  # a velocity of other than 3 values
    return COMMANDS_TOPIC, recv_ns[0], "Commands", m.SerializeToString()


def _checked(m: Any) -> int:
    n = len(m.recv_ns)
    if not (
        len(m.stamp_ns) == n == len(m.drone_id) == len(m.key) == len(m.yaw_rate_rps)
        and len(m.velocity_mps) == 3 * n
    ):
        raise ColumnsError(
            f"Commands columns disagree: {n} recv_ns, {len(m.stamp_ns)} stamp_ns, "
            f"{len(m.drone_id)} drone_id, {len(m.key)} key, {len(m.velocity_mps)} "
            f"velocity_mps (3 each), {len(m.yaw_rate_rps)} yaw_rate_rps"
        )
    return n


def inputs(m: Any) -> list[tuple[str, int, VelocityCommand]]:
    """(kind, recv_ns, command) of each command of a `Commands` message (decoded with the
    log's own schema), in order: what the per-command records' decoding gives
    (`replay.decode`). Raises ColumnsError when the columns disagree in length."""
    _checked(m)
    v = list(m.velocity_mps)
    ids, stamps, yaws = m.drone_id, m.stamp_ns, m.yaw_rate_rps
    out = []
    for k, recv in enumerate(m.recv_ns):
        x, y, z = v[3 * k : 3 * k + 3]
        out.append(("cmd_vel", recv, new_command(ids[k], stamps[k], (x, y, z), yaws[k])))
    return out


def record_of(m: Any, k: int) -> Record:
    """The `VelocityCommand` record the per-command format writes for command `k` of `m`."""
    v = m.velocity_mps
    return encoding.command_record(
        schemas.VelocityCommandMsg(),
        m.key[k],
        m.recv_ns[k],
        m.drone_id[k],
        m.stamp_ns[k],
        (v[3 * k], v[3 * k + 1], v[3 * k + 2]),
        m.yaw_rate_rps[k],
    )
