"""Operator keys and signed stop/release/heartbeat payloads for the stop tests."""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path

from supervisor.shim.keys import write_key_file
from supervisor.stops import envelope as env
from supervisor.stops.latch import FLEET, HOLD, Release, Scope, Stop

_seq = itertools.count(1)
ZONE_POLYGON = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))


def operator_key(tmp_path: Path, op_id: str) -> tuple[Path, bytes]:
    key = os.urandom(32)
    path = tmp_path / f"operator-{op_id}.key"
    write_key_file(path, key)
    return path, key


def stop_payload(
    key: bytes,
    stop_id: str,
    scope: Scope | None = None,
    action: str = HOLD,
    op: str = "alice",
    stamp_ns: int | None = None,
) -> bytes:
    stamp = time.time_ns() if stamp_ns is None else stamp_ns
    s = Stop(stop_id, scope or Scope(FLEET), action, "test stop", op, stamp)
    return env.seal(env.stop_body(s, next(_seq)), key, env.STOP_KEY)


def release_payload(
    key: bytes, scope: Scope | None = None, op: str = "alice", stamp_ns: int | None = None
) -> bytes:
    stamp = time.time_ns() if stamp_ns is None else stamp_ns
    r = Release(scope or Scope(FLEET), "test release", op, stamp)
    return env.seal(env.release_body(r, next(_seq)), key, env.RELEASE_KEY)


def heartbeat_payload(
    key: bytes, interlock_id: str, timeout_ms: float, tripped: bool = False
) -> bytes:
    hb = env.Heartbeat(
        interlock_id, Scope(FLEET), HOLD, round(timeout_ms * 1e6), tripped, next(_seq),
        time.time_ns(),
    )  # fmt: skip
    return env.seal(env.heartbeat_body(hb), key, env.heartbeat_key(interlock_id))
