"""A run of applied poses or commands as one record of columns, and back to its inputs.

The per-input format (`input_records = "per_input"`) writes one `Pose` or `VelocityCommand`
record per applied input, on the drone's `/drone/<id>/pose` or `/drone/<id>/cmd_vel` channel.
The per-batch format (the default) writes each run of consecutive poses, and each run of
consecutive commands (an iteration's, as the service applies them: a run ends at any other
record, so the log keeps the order of application), as one `Poses` record on
`/fleetsafe/poses` or one `Commands` record on `/fleetsafe/commands`: the same fields, one
packed column each; a run of fewer than RUN_MIN inputs keeps its per-input records, which
cost less. Readers take both, in any mix.

It exists for the writer's cost (issue 20): at 50 Hz commands and 10 Hz poses, inputs are
nearly every record of a fleet's log, and each cost the writer a protobuf message, an MCAP
message record and a chain link (figures in docs/recording.md, "Input records").

What a reader sees is unchanged: `commands` and `poses` spell a record back into the inputs the
per-input records would have given, value for value, and `command_record` and `pose_record`
into the very per-input record bytes (the snapshot of a rotated file carries those); `RUNS`
names both for the readers (`replay.recompute`, `replay.play`).
tests/recording/test_input_columns.py holds the two formats equal.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import chain
from typing import Any

from supervisor.core.inputs import Pose, VelocityCommand, new_command, new_pose
from supervisor.recording import encoding, schemas
from supervisor.recording.encoding import Record

COMMANDS_TOPIC = "/fleetsafe/commands"
POSES_TOPIC = "/fleetsafe/poses"

# packed items (`transfer.pack_input`): "C" (tag, key, recv_ns, drone_id, stamp_ns,
# velocity_mps, yaw_rate_rps), "P" (tag, key, recv_ns, drone_id, stamp_ns, position_m,
# orientation_wxyz, velocity_mps)
Item = Sequence[Any]


# Runs shorter than this are written one record per input: a record of columns costs about
# 8 µs more than one per-input record, and pays for itself from 4 inputs on (a command: 12.9 /
# 6.6 / 5.1 / 4.2 / 2.7 µs an input in runs of 1 / 2 / 3 / 4 / 8 against 4.5-4.6 per input; a
# pose 15.2 / 8.8 / 6.8 / 5.7 / 3.6 against 5.2-5.7; `LogWriter.write` of the records included,
# timeit, best of 5, 18 Dec). So a small fleet's log, a few inputs an iteration, keeps the
# per-input records, and a large fleet's has about two input records an iteration.
RUN_MIN = 4


class ColumnsError(ValueError):
    """A `Commands` or `Poses` record whose columns disagree in length."""


def encode_commands(items: Sequence[Item]) -> Record:
    """The `Commands` record of a run of "C" items, in order; its log time the first's
    `recv_ns` (the writer keeps a channel's log time from going backwards). Each column is one
    `extend` from C (upb converts ints, bools and numpy scalars to doubles as `float` does): a
    run of 180 commands 0.84 -> 0.43 µs a command against a `float()` per value."""
    _, key, recv_ns, drone_id, stamp_ns, velocity_mps, yaw_rate_rps = zip(*items, strict=True)
    m = schemas.CommandsMsg()
    m.recv_ns.extend(recv_ns)
    m.stamp_ns.extend(stamp_ns)
    m.drone_id.extend(drone_id)
    m.key.extend(key)
    m.velocity_mps.extend(chain.from_iterable(velocity_mps))
    m.yaw_rate_rps.extend(yaw_rate_rps)
    _commands_checked(m)  # a velocity of other than 3 values
    return COMMANDS_TOPIC, recv_ns[0], "Commands", m.SerializeToString()


def encode_poses(items: Sequence[Item]) -> Record:
    """The `Poses` record of a run of "P" items, in order (log time as `encode_commands`)."""
    _, key, recv_ns, drone_id, stamp_ns, position_m, orientation, velocity_mps = zip(
        *items, strict=True
    )
    m = schemas.PosesMsg()
    m.recv_ns.extend(recv_ns)
    m.stamp_ns.extend(stamp_ns)
    m.drone_id.extend(drone_id)
    m.key.extend(key)
    m.position_m.extend(chain.from_iterable(position_m))
    m.orientation_wxyz.extend(chain.from_iterable(orientation))
    m.velocity_mps.extend(chain.from_iterable(velocity_mps))
    _poses_checked(m)
    return POSES_TOPIC, recv_ns[0], "Poses", m.SerializeToString()


def _commands_checked(m: Any) -> None:
    n = len(m.recv_ns)
    if not (
        len(m.stamp_ns) == len(m.drone_id) == len(m.key) == len(m.yaw_rate_rps) == n
        and len(m.velocity_mps) == 3 * n
    ):
        raise ColumnsError(
            f"Commands columns disagree: {n} recv_ns, {len(m.stamp_ns)} stamp_ns, "
            f"{len(m.drone_id)} drone_id, {len(m.key)} key, {len(m.velocity_mps)} velocity_mps "
            f"(3 a command), {len(m.yaw_rate_rps)} yaw_rate_rps"
        )


def _poses_checked(m: Any) -> None:
    n = len(m.recv_ns)
    if not (
        len(m.stamp_ns) == len(m.drone_id) == len(m.key) == n
        and len(m.position_m) == len(m.velocity_mps) == 3 * n
        and len(m.orientation_wxyz) == 4 * n
    ):
        raise ColumnsError(
            f"Poses columns disagree: {n} recv_ns, {len(m.stamp_ns)} stamp_ns, "
            f"{len(m.drone_id)} drone_id, {len(m.key)} key, {len(m.position_m)} position_m, "
            f"{len(m.orientation_wxyz)} orientation_wxyz, {len(m.velocity_mps)} velocity_mps "
            f"(3, 4 and 3 a pose)"
        )


def commands(m: Any) -> list[tuple[str, int, VelocityCommand]]:
    """(kind, recv_ns, command) of each command of a `Commands` message (decoded with the
    log's own schema), in order: what the per-input records' decoding gives (`replay.decode`).
    Raises ColumnsError when the columns disagree in length."""
    _commands_checked(m)
    v = list(m.velocity_mps)
    ids, stamps, yaws = m.drone_id, m.stamp_ns, m.yaw_rate_rps
    out = []
    for k, recv in enumerate(m.recv_ns):
        x, y, z = v[3 * k : 3 * k + 3]
        out.append(("cmd_vel", recv, new_command(ids[k], stamps[k], (x, y, z), yaws[k])))
    return out


def poses(m: Any) -> list[tuple[str, int, Pose]]:
    """(kind, recv_ns, pose) of each pose of a `Poses` message, as `commands`."""
    _poses_checked(m)
    p, q, v = list(m.position_m), list(m.orientation_wxyz), list(m.velocity_mps)
    ids, stamps = m.drone_id, m.stamp_ns
    out = []
    for k, recv in enumerate(m.recv_ns):
        i, j = 3 * k, 4 * k
        position, velocity = (p[i], p[i + 1], p[i + 2]), (v[i], v[i + 1], v[i + 2])
        pose = new_pose(ids[k], stamps[k], position, (q[j], q[j + 1], q[j + 2], q[j + 3]), velocity)
        out.append(("pose", recv, pose))
    return out


def command_record(m: Any, k: int) -> Record:
    """The `VelocityCommand` record the per-input format writes for command `k` of `m`."""
    v = m.velocity_mps
    return encoding.command_record(
        schemas.VelocityCommandMsg(), m.key[k], m.recv_ns[k], m.drone_id[k], m.stamp_ns[k],
        (v[3 * k], v[3 * k + 1], v[3 * k + 2]), m.yaw_rate_rps[k],
    )  # fmt: skip


def pose_record(m: Any, k: int) -> Record:
    """The `Pose` record the per-input format writes for pose `k` of `m`."""
    p, q, v = m.position_m, m.orientation_wxyz, m.velocity_mps
    i, j = 3 * k, 4 * k
    return encoding.pose_record(
        schemas.PoseMsg(), m.key[k], m.recv_ns[k], m.drone_id[k], m.stamp_ns[k],
        (p[i], p[i + 1], p[i + 2]), (q[j], q[j + 1], q[j + 2], q[j + 3]),
        (v[i], v[i + 1], v[i + 2]),
    )  # fmt: skip


# schema name -> (its runs' inputs, the per-input schema each is applied as)
RUNS: dict[str, tuple[Callable[[Any], list[tuple[str, int, Any]]], str]] = {
    "Commands": (commands, "VelocityCommand"),
    "Poses": (poses, "Pose"),
}
