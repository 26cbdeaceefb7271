"""Publishing decisions: limited commands and caps, per drone, sealed when a key is set.

Limited command: on every served command, and from the watchdog as a hover/zero while a drone's
pose or command is stale or invalid (on the transition, then every `hover_repeat_s`). Caps: with
a served command when the binding changed, or when the cap moved by more than 2 % and
`caps_interval_s` passed since the last; with a command or from the watchdog at least every
`caps_keepalive_s`. `seq` increases per supervisor and message kind.

Rows: `k` indexes the `DecisionBatch` (which may cover a subset of the fleet), `i` the fleet.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Sequence
from json.encoder import encode_basestring  # what json.dumps(str, ensure_ascii=False) returns

import msgspec
import numpy as np

from supervisor.core.decision import DecisionBatch, RowLists
from supervisor.core.reasons import Binding
from supervisor.core.state import NEVER
from supervisor.service.caps_body import caps_body
from supervisor.service.config import FleetConfig
from supervisor.service.rmw_graph import RmwGraph
from supervisor.service.transport import AttachedPut, Put, Transport
from supervisor.shim import envelope
from supervisor.shim.keys import load_key
from supervisor.wire import keys, ros2
from supervisor.wire.rmw_zenoh import AttachmentSource

# binding code -> "a hover/zero": a lookup table (np.isin costs ~20 µs per call)
# (codes are not contiguous: a code no member has is not a stop)
IS_STOP = np.array(
    [c in Binding.__members__.values() and Binding(c).hovers for c in range(max(Binding) + 1)],
    dtype=bool,
)
_LABELS = {int(b): b.label for b in Binding}
log = logging.getLogger("fleetsafe.outputs")
CAPS_CHANGE = 0.02  # a cap change worth a caps message before the keepalive: 2 % ...
CAPS_CHANGE_MIN_MPS = 0.01  # ... and at least 1 cm/s
# json.dumps(body, separators=(",", ":"), allow_nan=False) without building an encoder per call
_CAPS_JSON = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


class _Limited(msgspec.Struct):
    """An unsigned limited command, its fields in the canonical form's (sorted) order."""

    binding: str
    cap_mps: float
    cmd_stamp_ns: int
    drone_id: str
    reason: str
    seq: int
    stamp_ns: int
    supervisor_id: str
    velocity_mps: Sequence[float]
    yaw_rate_rps: float


_ENCODE = msgspec.json.Encoder().encode


def _unsigned_limited(
    drone_id: str, supervisor_id: str, seq: int, now: int, cmd_stamp: int,
    vel: Sequence[float], yaw: float, cap: float, binding: str, reason: str,
) -> bytes:  # fmt: skip
    """The unsigned limited command in the envelope's canonical form (`envelope.seal` with no
    key: `json.dumps`, keys sorted, no whitespace, `ensure_ascii=False`).

    msgspec writes it in ~0.9 µs where the f-string below takes ~3.1 (`python -m
    supervisor.service.outputs`), once per served command: ~2 µs of the decision thread's
    ~35 per command at 500 drones (issue 20). Its strings are escaped exactly as `json.dumps`
    escapes them and its floats are the same shortest round-trip digits, but it writes an
    exponent as `1e16` and `1e-7` where Python writes `1e+16` and `1e-07`, so a float that
    Python would write with an exponent (0 < |x| < 1e-4 or |x| >= 1e16, or not finite) takes
    the f-string, which is Python's own `repr` (tests/service/test_outputs.py holds both paths
    to `envelope.seal`)."""
    v0, v1, v2 = vel[0], vel[1], vel[2]
    if (
        (1e-4 <= abs(v0) < 1e16 or v0 == 0.0)
        and (1e-4 <= abs(v1) < 1e16 or v1 == 0.0)
        and (1e-4 <= abs(v2) < 1e16 or v2 == 0.0)
        and (1e-4 <= abs(yaw) < 1e16 or yaw == 0.0)
        and (1e-4 <= abs(cap) < 1e16 or cap == 0.0)
    ):
        return _ENCODE(
            _Limited(binding, cap, cmd_stamp, drone_id, reason, seq, now, supervisor_id, vel, yaw)
        )
    return (
        f'{{"binding":"{binding}","cap_mps":{cap!r},"cmd_stamp_ns":{cmd_stamp},'
        f'"drone_id":{encode_basestring(drone_id)},"reason":{encode_basestring(reason)},'
        f'"seq":{seq},"stamp_ns":{now},"supervisor_id":{encode_basestring(supervisor_id)},'
        f'"velocity_mps":[{v0!r},{v1!r},{v2!r}],"yaw_rate_rps":{yaw!r}}}'
    ).encode()


def _caps_payload(body: dict[str, object]) -> bytes:
    """An unsigned caps message: `body` as JSON, members in its order.

    msgspec writes it in ~1.0 µs where the json module's encoder takes ~8.1 (timeit, a
    separation-bound body), once per caps message: ~10 a second per drone near a person, and
    at 500 drones several thousand a second on the decision thread (figures in docs/service.md,
    "The fourth round"). The same JSON values: strings in UTF-8 rather than ASCII escapes (as in
    the signed caps' canonical form, `envelope.seal`), floats in the same shortest round-trip
    digits, with an exponent spelled `1e-7` where Python writes `1e-07`
    (tests/service/test_outputs.py holds the two to the same values bit for bit). Every float
    but `cap_mps` is finite or None by construction (`caps_body`); a non-finite `cap_mps`, which
    the core never gives, is refused by the json encoder as before, not written as null."""
    cap = body["cap_mps"]
    if isinstance(cap, float) and math.isfinite(cap):
        return _ENCODE(body)
    return _CAPS_JSON(body).encode()


def _attaching(put: AttachedPut, source: AttachmentSource) -> Put:
    """rmw_zenoh's attachment on every sample: the next sequence number, the wall clock at
    publication (epoch ns, as rmw_zenoh's `source_timestamp`) and the publisher's GID."""
    return lambda payload: put(payload, source.next(time.time_ns()))


class Outputs:
    def __init__(
        self, config: FleetConfig, transport: Transport, rmw: RmwGraph | None = None
    ) -> None:
        """`rmw`: the GIDs of the rmw_zenoh drones' publishers (required if there are any)."""
        n = len(config.drones)
        self.supervisor_id = config.supervisor_id
        self.ids = [d.id for d in config.drones]
        self.keys: list[bytes | None] = [
            None if d.key_file is None else load_key(d.key_file) for d in config.drones
        ]
        self.limited: list[Put] = []
        self.ros: list[bool] = []
        for d in config.drones:
            if d.codec == "rmw_zenoh" and d.ros_namespace is not None:
                if rmw is None:
                    raise ValueError(f"drone {d.id}: an rmw_zenoh drone needs the RmwGraph")
                out = rmw.limited[d.id]
                source = AttachmentSource(out.gid)
                self.limited.append(_attaching(transport.attached_publisher(out.key), source))
                self.ros.append(True)
                continue
            ros = d.codec == "ros2" and d.ros_namespace is not None
            key = keys.ros_cmd_vel_limited(d.ros_namespace or "") if ros else None
            self.limited.append(transport.publisher(key or keys.cmd_vel_limited(d.id), cdr=ros))
            self.ros.append(ros)
        self.caps: list[Put] = [transport.publisher(keys.caps(d.id)) for d in config.drones]
        self.caps_interval_ns = round(config.caps_interval_s * 1e9)
        self.caps_keepalive_ns = round(config.caps_keepalive_s * 1e9)
        self.hover_repeat_ns = round(config.hover_repeat_s * 1e9)
        # per drone, of the last caps sent: Python lists, read per served command (`_caps_due`
        # took ~0.45 µs per command reading numpy scalars, ~0.2 from lists), made arrays only
        # per watchdog tick
        self.last_caps_ns: list[int] = [NEVER] * n
        self.last_caps_binding: list[int] = [-1] * n
        self.last_caps_mps: list[float] = [math.nan] * n
        self.last_hover_ns = np.full(n, NEVER, dtype=np.int64)
        self.last_binding = np.full(n, -1, dtype=np.int64)  # of the last limited command sent
        self._lists_of: DecisionBatch | None = None  # the batch `_cols` were read from
        self._cols: RowLists | None = None
        # the reasons spelled for rows of that batch (batch row -> reason): each row's once,
        # for its limited command, its caps and the log (`reasons`)
        self._reasons: dict[int, str] = {}
        self.seq_limited = 0
        self.seq_caps = 0
        self.published_limited = 0
        self.published_caps = 0
        # outputs that raised (an encoder or the transport), by drone id: that drone's message
        # is lost (its shim's TTL then holds it), the rest of the iteration is still published
        self.failed: dict[str, int] = {}

    def _lists(self, batch: DecisionBatch) -> RowLists:
        """`batch.lists()`, once per batch: a watchdog tick's batch is read by `serve` and then
        by `watchdog` (~120 µs for 500 rows each time, at 50 ticks a second)."""
        if self._lists_of is not batch:
            self._lists_of, self._cols = batch, batch.lists()
            self._reasons = {}
        assert self._cols is not None
        return self._cols

    def _reason(self, batch: DecisionBatch, cols: RowLists, k: int) -> str:
        """`batch.reason(k)`, spelled once per row of the current batch (`_lists`)."""
        reason = self._reasons.get(k)
        if reason is None:
            reason = self._reasons[k] = batch.reason(k, cols)
        return reason

    def reasons(self, batch: DecisionBatch, rows: Sequence[int]) -> list[str]:
        """The reason of each of `rows` of `batch`, as its limited command or caps said it
        (spelled here for a row that published neither, a ROS 2 drone's twist), for the log:
        the writer process then need not spell them again. What it pays for: spelling a row's
        reason was ~20 % of the writer's CPU per served command at 500 drones (2.3 of 11.8
        µs, `python -m supervisor.recording.bench_writer --stages`), and the writer shares the
        decision process's cores."""
        cols = self._lists(batch)
        # the memo read inline, a call less per row: nearly every row has its reason already
        get = self._reasons.get
        return [get(k) or self._reason(batch, cols, k) for k in rows]

    def _limited(self, batch: DecisionBatch, cols: RowLists, k: int, i: int) -> None:
        """The limited command of batch row `k` (fleet row `i`); the caller records its binding
        in `last_binding` (one array write per batch, not per command)."""
        vel: list[float] = cols.limited_velocity_mps[k]
        yaw: float = cols.limited_yaw_rate_rps[k]
        if self.ros[i]:
            self.limited[i](ros2.encode_limited_twist((vel[0], vel[1], vel[2]), yaw))
            self.published_limited += 1
            return
        self.seq_limited += 1
        cmd_stamp: int = cols.command_stamp_ns[k]
        cmd_stamp = cmd_stamp if cmd_stamp != NEVER else 0
        cap: float = cols.cap_mps[k]
        binding = _LABELS[cols.binding[k]]
        key = self.keys[i]
        if key is None:
            payload = _unsigned_limited(
                self.ids[i], self.supervisor_id, self.seq_limited, batch.now_ns, cmd_stamp,
                vel, yaw, cap, binding, self._reason(batch, cols, k),
            )  # fmt: skip
        else:
            fields = {
                "drone_id": self.ids[i],
                "supervisor_id": self.supervisor_id,
                "seq": self.seq_limited,
                "stamp_ns": batch.now_ns,
                "cmd_stamp_ns": cmd_stamp,
                "velocity_mps": vel,
                "yaw_rate_rps": yaw,
                "cap_mps": cap,
                "binding": binding,
                "reason": self._reason(batch, cols, k),
            }
            payload = envelope.seal(fields, key, envelope.KIND_LIMITED)
        self.limited[i](payload)
        self.published_limited += 1

    def _caps(self, batch: DecisionBatch, cols: RowLists, k: int, i: int) -> None:
        self.seq_caps += 1
        body = caps_body(
            batch, k, self.supervisor_id, self.seq_caps, cols, self._reason(batch, cols, k)
        )
        key = self.keys[i]
        if key is None:
            payload = _caps_payload(body)
        else:
            payload = envelope.seal(body, key, envelope.KIND_CAPS)
        self.caps[i](payload)
        self.last_caps_ns[i] = batch.now_ns
        self.last_caps_binding[i] = cols.binding[k]
        self.last_caps_mps[i] = cols.cap_mps[k]
        self.published_caps += 1

    def _caps_due(self, cols: RowLists, k: int, i: int, now: int) -> bool:
        """Binding changed: now. Cap moved by more than CAPS_CHANGE (relative, at least
        CAPS_CHANGE_MIN_MPS): at most every caps_interval_s. Otherwise every keepalive."""
        if self.last_caps_binding[i] != cols.binding[k]:
            return True
        age = now - self.last_caps_ns[i]
        if age >= self.caps_keepalive_ns:
            return True
        if age < self.caps_interval_ns:
            return False
        last, cap = self.last_caps_mps[i], cols.cap_mps[k]
        return abs(cap - last) > max(CAPS_CHANGE * last, CAPS_CHANGE_MIN_MPS)

    def serve(
        self, batch: DecisionBatch, batch_rows: Sequence[int], drone_rows: Sequence[int]
    ) -> None:
        """Answer the commands of `drone_rows` (batch rows `batch_rows`): a limited command
        each, and caps when due."""
        if not len(drone_rows):
            return
        now = batch.now_ns
        cols = self._lists(batch)
        for k, i in zip(batch_rows, drone_rows, strict=True):
            try:
                self._limited(batch, cols, k, i)
                if self._caps_due(cols, k, i, now):
                    self._caps(batch, cols, k, i)
            except Exception:
                self._failure(i)
        idx = np.asarray(drone_rows, dtype=np.int64)
        codes = batch.binding[np.asarray(batch_rows, dtype=np.int64)]
        self.last_binding[idx] = codes
        stops = IS_STOP[codes]
        self.last_hover_ns[idx[stops]] = now
        self.last_hover_ns[idx[~stops]] = NEVER

    def _failure(self, i: int) -> None:
        """An output of fleet row `i` raised: counted, logged on the drone's first failure and
        then every 1,000th, and never allowed to stop the other drones' outputs."""
        drone = self.ids[i]
        n = self.failed[drone] = self.failed.get(drone, 0) + 1
        if n == 1 or n % 1000 == 0:
            log.exception("output for drone %s failed (%d so far)", drone, n)

    def hovering(self, limit: int = 50) -> dict[str, object]:
        """Drones whose last limited command was a hover or zero, by reason (status)."""
        codes = self.last_binding
        stopped = np.flatnonzero((codes >= 0) & IS_STOP[np.maximum(codes, 0)]).tolist()
        by_reason: dict[str, int] = {}
        for i in stopped:
            label = _LABELS[int(codes[i])]
            by_reason[label] = by_reason.get(label, 0) + 1
        return {
            "count": len(stopped),
            "by_reason": by_reason,
            "drones": [self.ids[i] for i in stopped[:limit]],
        }

    def watchdog(self, batch: DecisionBatch, served: Sequence[int]) -> list[int]:
        """Hover/zero for stale or invalid drones and caps keepalives, from a whole-fleet
        batch (batch row = fleet row). Returns the rows it published."""
        now = batch.now_ns
        heard = (batch.pose_stamp_ns != NEVER) | (batch.command_stamp_ns != NEVER)
        stops = IS_STOP[batch.binding] & heard
        hover_due = stops & (now - self.last_hover_ns >= self.hover_repeat_ns)
        last_caps_ns = np.array(self.last_caps_ns, dtype=np.int64)
        caps_due = heard & (
            (now - last_caps_ns >= self.caps_keepalive_ns)
            | (np.array(self.last_caps_binding, dtype=np.int64) != batch.binding)
        )
        if len(served):
            hover_due[np.asarray(served)] = False
            caps_due[np.asarray(served)] = False
        out = []
        due = np.flatnonzero(hover_due | caps_due).tolist()
        cols = self._lists(batch) if due else None
        for i in due:
            assert cols is not None
            try:
                if hover_due[i]:
                    self._limited(batch, cols, i, i)
                    self.last_hover_ns[i] = now
                    self.last_binding[i] = cols.binding[i]
                if caps_due[i]:
                    self._caps(batch, cols, i, i)
            except Exception:
                self._failure(i)
            out.append(i)
        self.last_hover_ns[~stops] = NEVER  # the next stop is sent at once
        return out


def _main() -> None:  # pragma: no cover - prints this machine's figures
    import timeit
    from functools import partial

    args = ("b17", "bench", 123456, 1_800_000_000_000_000_000, 1_799_999_999_990_000_000,
            [0.8123456789, -0.25, 0.0], 0.125, 1.2345678901234, "separation",
            "separation cap 1.23 m/s for torso at tilt model 0° (person p3 at 2.41 m)")  # fmt: skip
    slow = (*args[:5], [1.5e-7, -0.25, 0.0], *args[6:])  # an exponent: the f-string
    for name, a in (("msgspec", args), ("f-string", slow)):
        n = 200_000
        best = min(timeit.repeat(partial(_unsigned_limited, *a), number=n, repeat=5))
        print(f"{name:>8}: {best / n * 1e6:.2f} µs per limited command")


if __name__ == "__main__":
    _main()
