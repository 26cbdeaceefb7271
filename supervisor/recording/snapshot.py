"""The state a rotated file needs to be audited alone, derived from the records written.

The core's input state is a function of the inputs applied: per drone, its last accepted pose
and command and whether a refusal has since marked either invalid (with the reason that the
decision shows); per detection source, its last accepted frame and whether a refusal has since
marked it stale (fusion and freshness are computed from those at each decision). `StateSnapshot`
watches every record `LogWriter` writes and keeps the few that still determine that state:

- per drone: the last accepted pose and command, the last refusal of each after it, and the
  refusal whose reason the drone's invalid reason still is;
- per source (in the order sources were first met, which fixes the order of unconfigured
  ones): the last accepted frame and the last refusal after it;
- every stop and release (`StopEvent`, refusals left out): the operator-stop latch is a
  function of them all, in order, and they are a few human acts.

`entries()` gives them in write order per drone and per source; applied in that order to a
freshly built state they give the same state as the whole log before them (the drones' and
sources' states are independent of each other). Refusals are placed by
`supervisor.core.inputs.rejection_effect`, the service's own rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from supervisor.core.inputs import Rejected, rejection_effect
from supervisor.recording import input_columns, schemas
from supervisor.recording.encoding import Record

# (topic, log_time_ns, schema message name, data, file_seq, sequence): a record as written
Entry = tuple[str, int, str, bytes, int, int]


# Input `k` of a `Poses` or `Commands` record written at (file_seq, seq), with the function that
# spells its per-input record (`input_columns.pose_record`, `command_record`): its entry is
# spelled only when a snapshot is written, so a logged input costs the snapshot no encoding (a
# tuple: ~0.3 µs an input cheaper than an object)
_Row = tuple[Callable[[Any, int], Record], Any, int, tuple[int, int]]


def _entry(e: Entry | _Row) -> Entry:
    if len(e) == 6:
        return e
    spell, m, k, seq = e
    topic, log_time_ns, message, data = spell(m, k)
    return (topic, log_time_ns, message, data, *seq)


@dataclass
class _Drone:
    pose: Entry | _Row | None = None
    cmd: Entry | _Row | None = None
    pose_refused: Entry | None = None  # the last pose refusal after the last accepted pose
    cmd_refused: Entry | None = None
    pose_invalid: bool = False
    cmd_invalid: bool = False
    reason: Entry | None = None  # the refusal the invalid reason comes from

    def accept_pose(self, e: Entry | _Row) -> None:
        self.pose, self.pose_refused, self.pose_invalid = e, None, False
        if not self.cmd_invalid:
            self.reason = None

    def accept_command(self, e: Entry | _Row) -> None:
        self.cmd, self.cmd_refused, self.cmd_invalid = e, None, False
        if not self.pose_invalid:
            self.reason = None

    def entries(self) -> list[Entry]:
        pose = None if self.pose is None else _entry(self.pose)
        cmd = None if self.cmd is None else _entry(self.cmd)
        kept = {e[4:]: e for e in (pose, cmd, self.pose_refused, self.cmd_refused,
                                   self.reason) if e is not None}  # fmt: skip
        return [kept[k] for k in sorted(kept)]


@dataclass
class _Source:
    frame: Entry | None = None
    refused: Entry | None = None

    def accept(self, e: Entry) -> None:
        self.frame, self.refused = e, None

    def entries(self) -> list[Entry]:
        return [e for e in (self.frame, self.refused) if e is not None]


def _latches(e: Entry) -> bool:
    """A StopEvent that changed the latch (a stop or a release; not a refusal)."""
    return bool(schemas.StopEventMsg.FromString(e[3]).event in ("stop", "release"))


@dataclass
class StateSnapshot:
    drones: dict[str, _Drone] = field(default_factory=dict)
    sources: dict[str, _Source] = field(default_factory=dict)  # in first-met order
    _topics: dict[str, tuple[str, str]] = field(default_factory=dict)  # topic -> (kind, id)
    stops: list[Entry] = field(default_factory=list)  # StopEvent stops and releases, in order
    # a run of drops begun and not yet resynced (its RecorderDropsBegin): a file rotated
    # inside the run says so again after its Snapshot, so that it audits alone (drop_runs)
    open_run: Entry | None = None

    def _where(self, topic: str) -> tuple[str, str]:
        hit = self._topics.get(topic)
        if hit is None:
            parts = topic.split("/")
            if len(parts) == 4 and parts[1] == "drone":
                hit = (parts[3], parts[2])  # ("pose" | "cmd_vel" | "decision", drone)
            elif len(parts) == 3 and parts[1] == "detections":
                hit = ("detections", parts[2])
            else:
                hit = ("", "")
            self._topics[topic] = hit
        return hit

    def observe(self, e: Entry) -> None:
        """One record as written (called for every record; the common case is one lookup)."""
        message = e[2]
        if message == "Pose" or message == "VelocityCommand":
            d = self._drone(self._where(e[0])[1])
            if message == "Pose":
                d.accept_pose(e)
            else:
                d.accept_command(e)
        elif message == "Commands":
            self._commands(e)
        elif message == "Poses":
            self._poses(e)
        elif message == "Detections":
            self._source(self._where(e[0])[1]).accept(e)
        elif message == "Rejected":
            self._refused(e)
        elif message == "StopEvent" and _latches(e):
            self.stops.append(e)
        elif message == "RecorderResync":
            self._resync(e)
        elif message == "RecorderDropsBegin":
            self.open_run = e

    def observer(self, topic: str, message: str) -> Callable[[Entry], None] | None:
        """What `observe` does with a record of `message` on `topic`, looked up once for the
        topic: a pose's or command's drone, a frame's source, or None for the records it
        ignores (decisions, checkpoints, sessions). `LogWriter` keeps it per topic, so a
        record costs one call instead of `observe`'s comparisons and two lookups (its figure
        is `LogWriter.write`'s). Called when the topic's first record is written, so drones and
        sources are met in the same order as through `observe`."""
        if message == "Pose":
            return self._drone(self._where(topic)[1]).accept_pose
        if message == "VelocityCommand":
            return self._drone(self._where(topic)[1]).accept_command
        if message == "Detections":
            return self._source(self._where(topic)[1]).accept
        if message == "Commands":
            return self._commands
        if message == "Poses":
            return self._poses
        if message in ("Rejected", "StopEvent", "RecorderResync", "RecorderDropsBegin"):
            return self.observe
        return None

    def _resync(self, e: Entry) -> None:
        """A `RecorderResync`: each of its inputs observed in turn, as its own record (they are
        the inputs of a run of drops that the records written so far lack)."""
        self.open_run = None
        m = schemas.RecorderResyncMsg.FromString(e[3])
        for x in m.entries:
            self.observe((x.topic, x.log_time_ns, x.schema, x.data, x.file_seq, x.sequence))

    def _commands(self, e: Entry) -> None:
        """A `Commands` record: each of its commands accepted in turn, as its own record."""
        m = schemas.CommandsMsg.FromString(e[3])
        seq, spell, drone = (e[4], e[5]), input_columns.command_record, self._drone
        for k, drone_id in enumerate(m.drone_id):
            drone(drone_id).accept_command((spell, m, k, seq))

    def _poses(self, e: Entry) -> None:
        """A `Poses` record: each of its poses accepted in turn, as its own record."""
        m = schemas.PosesMsg.FromString(e[3])
        seq, spell, drone = (e[4], e[5]), input_columns.pose_record, self._drone
        for k, drone_id in enumerate(m.drone_id):
            drone(drone_id).accept_pose((spell, m, k, seq))

    def _drone(self, drone_id: str) -> _Drone:
        d = self.drones.get(drone_id)
        if d is None:
            d = self.drones[drone_id] = _Drone()
        return d

    def _source(self, source_id: str) -> _Source:
        s = self.sources.get(source_id)
        if s is None:
            s = self.sources[source_id] = _Source()
        return s

    def _refused(self, e: Entry) -> None:
        m = schemas.RejectedMsg.FromString(e[3])
        r = Rejected(
            m.key,
            m.drone_id if m.has_drone_id else None,
            m.source_id if m.has_source_id else None,
            m.reason,
        )
        effect = rejection_effect(r)
        if effect is None:
            return
        kind, target, _detail = effect
        if kind == "detections":
            self._source(target).refused = e
            return
        d = self._drone(target)
        if kind == "pose":
            d.pose_refused, d.pose_invalid = e, True
        else:
            d.cmd_refused, d.cmd_invalid = e, True
        d.reason = e

    def entries(self) -> list[Entry]:
        out: list[Entry] = []
        for s in self.sources.values():
            out.extend(s.entries())
        for d in self.drones.values():
            out.extend(d.entries())
        out.extend(self.stops)
        return out

    def message(self, file_seq: int, stamp_ns: int) -> bytes:
        m = schemas.SnapshotMsg(file_seq=file_seq, stamp_ns=stamp_ns)
        for topic, log_time_ns, message, data, seq_file, seq in self.entries():
            m.entries.add(
                topic=topic,
                schema=message,
                log_time_ns=log_time_ns,
                data=data,
                file_seq=seq_file,
                sequence=seq,
            )
        return bytes(m.SerializeToString())
