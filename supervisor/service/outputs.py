"""Publishing decisions: limited commands and caps, per drone, sealed when a key is set.

Limited command: on every served command, and from the watchdog as a hover/zero while a drone's
pose or command is stale or invalid (on the transition, then every `hover_repeat_s`). Caps: with
a served command when the binding changed or `caps_interval_s` passed, and from the watchdog at
least every `caps_keepalive_s`. `seq` increases per supervisor and message kind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from supervisor.core.decision import DecisionBatch
from supervisor.core.reasons import Binding
from supervisor.core.state import NEVER
from supervisor.service.config import FleetConfig
from supervisor.service.transport import Put, Transport
from supervisor.shim import envelope
from supervisor.shim.keys import load_key
from supervisor.wire import keys, ros2

_STOPS = np.array([int(b) for b in Binding if b.hovers], dtype=np.int64)
_LABELS = {int(b): b.label for b in Binding}


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def caps_body(batch: DecisionBatch, i: int) -> dict[str, Any]:
    d = batch.row(i).to_dict()
    d["caps_mps"] = {k: _finite(v) for k, v in d["caps_mps"].items()}
    near = d["nearest_person"]
    if near is not None:
        near["distance_m"] = _finite(near["distance_m"])
    d["impact_tilt_deg"] = _finite(d["impact_tilt_deg"])
    d["tilt_deg"] = _finite(d["tilt_deg"])
    return d


class Outputs:
    def __init__(self, config: FleetConfig, transport: Transport) -> None:
        n = len(config.drones)
        self.supervisor_id = config.supervisor_id
        self.ids = [d.id for d in config.drones]
        self.keys: list[bytes | None] = [
            None if d.key_file is None else load_key(d.key_file) for d in config.drones
        ]
        self.limited: list[Put] = []
        self.ros: list[bool] = []
        for d in config.drones:
            if d.codec == "ros2" and d.ros_namespace:
                self.limited.append(
                    transport.publisher(keys.ros_cmd_vel_limited(d.ros_namespace), cdr=True)
                )
                self.ros.append(True)
            else:
                self.limited.append(transport.publisher(keys.cmd_vel_limited(d.id)))
                self.ros.append(False)
        self.caps: list[Put] = [transport.publisher(keys.caps(d.id)) for d in config.drones]
        self.caps_interval_ns = round(config.caps_interval_s * 1e9)
        self.caps_keepalive_ns = round(config.caps_keepalive_s * 1e9)
        self.hover_repeat_ns = round(config.hover_repeat_s * 1e9)
        self.last_caps_ns = np.full(n, NEVER, dtype=np.int64)
        self.last_caps_binding = np.full(n, -1, dtype=np.int64)
        self.last_hover_ns = np.full(n, NEVER, dtype=np.int64)
        self.seq_limited = 0
        self.seq_caps = 0
        self.published_limited = 0
        self.published_caps = 0

    def _limited(self, batch: DecisionBatch, i: int) -> None:
        v = batch.limited_velocity_mps[i]
        vel = (float(v[0]), float(v[1]), float(v[2]))
        yaw = float(batch.limited_yaw_rate_rps[i])
        if self.ros[i]:
            self.limited[i](ros2.encode_limited_twist(vel, yaw))
        else:
            self.seq_limited += 1
            cmd_stamp = int(batch.command_stamp_ns[i])
            fields = {
                "drone_id": self.ids[i],
                "supervisor_id": self.supervisor_id,
                "seq": self.seq_limited,
                "stamp_ns": batch.now_ns,
                "cmd_stamp_ns": cmd_stamp if cmd_stamp != NEVER else 0,
                "velocity_mps": list(vel),
                "yaw_rate_rps": yaw,
                "cap_mps": float(batch.cap_mps[i]),
                "binding": _LABELS[int(batch.binding[i])],
                "reason": batch.reason(i),
            }
            self.limited[i](envelope.seal(fields, self.keys[i], envelope.KIND_LIMITED))
        self.published_limited += 1

    def _caps(self, batch: DecisionBatch, i: int) -> None:
        self.seq_caps += 1
        body = caps_body(batch, i)
        body["supervisor_id"] = self.supervisor_id
        body["seq"] = self.seq_caps
        self.caps[i](envelope.seal(body, self.keys[i], envelope.KIND_CAPS))
        self.last_caps_ns[i] = batch.now_ns
        self.last_caps_binding[i] = int(batch.binding[i])
        self.published_caps += 1

    def serve(self, batch: DecisionBatch, rows: Sequence[int]) -> None:
        """Answer the commands of `rows`: a limited command each, and caps when due."""
        now = batch.now_ns
        for i in rows:
            self._limited(batch, i)
            if (
                now - self.last_caps_ns[i] >= self.caps_interval_ns
                or self.last_caps_binding[i] != batch.binding[i]
            ):
                self._caps(batch, i)
        if len(rows):
            idx = np.asarray(rows, dtype=np.int64)
            stops = np.isin(batch.binding[idx], _STOPS)
            self.last_hover_ns[idx[stops]] = now
            self.last_hover_ns[idx[~stops]] = NEVER

    def watchdog(self, batch: DecisionBatch, served: Sequence[int]) -> list[int]:
        """Hover/zero for stale or invalid drones and caps keepalives; the rows it published."""
        now = batch.now_ns
        heard = (batch.pose_stamp_ns != NEVER) | (batch.command_stamp_ns != NEVER)
        stops = np.isin(batch.binding, _STOPS) & heard
        hover_due = stops & (now - self.last_hover_ns >= self.hover_repeat_ns)
        caps_due = heard & (
            (now - self.last_caps_ns >= self.caps_keepalive_ns)
            | (self.last_caps_binding != batch.binding)
        )
        if len(served):
            hover_due[np.asarray(served)] = False
            caps_due[np.asarray(served)] = False
        out = []
        for i in np.flatnonzero(hover_due | caps_due).tolist():
            if hover_due[i]:
                self._limited(batch, i)
                self.last_hover_ns[i] = now
            if caps_due[i]:
                self._caps(batch, i)
            out.append(i)
        self.last_hover_ns[~stops] = NEVER  # the next stop is sent at once
        return out
