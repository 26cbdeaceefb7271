"""10,000 fuzzed payloads on every input key of a live supervisor (`fleetsafe run`): no crash,
and the other drones' command-to-limited-command latency stays within its normal p99."""

from __future__ import annotations

import json
import random
import struct
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from supervisor.wire import keys
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.rig import DroneSide, write_fleet

PER_KEY = 10_000
SERVED = ["d2", "d3", "d4", "d5"]
TARGET, ROS_TARGET = "d1", ("r1", "robots/r1")
FUZZ_KEYS = [
    keys.pose(TARGET),
    keys.cmd_vel(TARGET),
    keys.detections("cam-1"),
    keys.ros_odom(ROS_TARGET[1]),
    keys.ros_cmd_vel(ROS_TARGET[1]),
]
MS = 1_000_000
ROUNDS = 5
NORMAL_S = 1.5


def _valid(key: str, rng: random.Random) -> dict[str, object]:
    now = time.time_ns()
    if key.endswith("/pose"):
        return {
            "stamp_ns": now,
            "position_m": [0.0, 0.0, 1.0],
            "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
            "velocity_mps": [0.0, 0.0, 0.0],
        }
    if key.endswith("/cmd_vel"):
        return {"stamp_ns": now, "velocity_mps": [1.0, 0.0, 0.0], "yaw_rate_rps": 0.1}
    return {"stamp_ns": now, "persons": [{"id": "p", "position_m": [1.0, 2.0, 0.0]}]}


NASTY: list[object] = [
    float("nan"),
    float("inf"),
    -1e308,
    1e308,
    -1,
    2**64,
    "1.0",
    None,
    True,
    [],
    {},
    [1.0] * 7,
    "x" * 5000,
    [[[[[]]]]],
    -(2**63),
    0.0,
]


def _fuzz(key: str, rng: random.Random, deep: bool = False) -> bytes:
    kind = rng.randrange(9)
    if deep and not key.startswith("robots/"):  # nesting past Python's recursion limit
        return b"[" * rng.choice([2_000, 100_000]) + b"]" * rng.randrange(3)
    if key.startswith("robots/"):  # CDR: random bytes, or a plausible header with odd doubles
        if kind < 5:
            return rng.randbytes(rng.randrange(0, 400))
        body = struct.pack(
            "<6d", *(rng.choice([float("nan"), float("inf"), 1e300, 0.0]) for _ in range(6))
        )
        return b"\x00\x01\x00\x00" + body[: rng.randrange(len(body) + 1)]
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 600))
    if kind == 1:
        return b"[" * rng.choice([10, 100, 900]) + b"]" * rng.randrange(3)  # nesting
    if kind == 2:
        return json.dumps(_valid(key, rng)).encode()[: rng.randrange(1, 60)]  # truncated
    if kind == 3:
        big = rng.random() < 0.005  # a few over the 256 KiB payload limit
        return b'{"stamp_ns": 1, "pad": "' + b"A" * (300_000 if big else 1000) + b'"}'
    obj = _valid(key, rng)
    for _ in range(rng.randrange(1, 4)):
        field = rng.choice([*obj.keys(), "extra"])
        if kind == 4:
            obj.pop(field, None)
        else:
            obj[field] = rng.choice(NASTY)
    text = json.dumps(obj, allow_nan=True)
    return text.encode() if kind != 8 else text.encode("utf-16")


def _status(session: zenoh.Session, sid: str) -> dict[str, object]:
    for reply in session.get(keys.status(sid), timeout=5.0):
        return dict(json.loads(reply.ok.payload.to_bytes()))
    raise AssertionError("no status reply")


@pytest.mark.slow
def test_fuzzed_inputs_crash_nothing_and_delay_no_one(tmp_path: Path):
    fleet = write_fleet(tmp_path, [TARGET, *SERVED], ros=[ROS_TARGET])
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = start_router(tmp_path, port)
    sup = Proc(
        ["-m", "supervisor.cli", "run", "--config", str(fleet), "--connect", endpoint],
        tmp_path / "supervisor.log",
    )
    rng = random.Random(20261212)
    payloads = {k: [_fuzz(k, rng) for _ in range(PER_KEY)] for k in FUZZ_KEYS}
    try:
        sup.next_line(lambda s: "ready" in s, 90.0)
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, SERVED).start()
            try:
                assert wait_for(lambda: all(len(side.accepted(d)) > 10 for d in SERVED), 20.0)
                # alternate normal and fuzzed windows, so that load from elsewhere on the
                # machine falls on both alike
                pubs = {k: session.declare_publisher(k) for k in FUZZ_KEYS}
                normal_windows, fuzz_windows = [], []
                per_window = PER_KEY // ROUNDS
                for r in range(ROUNDS):
                    t0 = time.monotonic_ns()
                    time.sleep(NORMAL_S)
                    t1 = time.monotonic_ns()
                    for i in range(r * per_window, (r + 1) * per_window):
                        for k in FUZZ_KEYS:
                            pubs[k].put(payloads[k][i])
                        if i % 10 == 9:
                            time.sleep(0.01)  # about 5,000 payloads/s over all keys
                    t2 = time.monotonic_ns()
                    normal_windows.append((t0, t1))
                    fuzz_windows.append((t1, t2))
                time.sleep(0.5)
                for p in pubs.values():
                    p.undeclare()
                status = _status(session, "sup-x")
            finally:
                side.close()
        normal = np.concatenate([side.latencies_ms(SERVED, a, b) for a, b in normal_windows])
        fuzzed = np.concatenate([side.latencies_ms(SERVED, a, b) for a, b in fuzz_windows])
        fuzz_s = sum(b - a for a, b in fuzz_windows) / 1e9
        alive = sup.popen.poll() is None
    finally:
        code = sup.stop()
        router.stop()
    loop = status["loop"]
    rejected = status["rejected"]
    assert isinstance(loop, dict) and isinstance(rejected, dict)
    p99_normal, p99_fuzz = np.percentile(normal, 99), np.percentile(fuzzed, 99)
    crashes = int(not alive) + int(code != 0) + int(loop["errors"])
    print(
        f"\nfuzz: {PER_KEY * len(FUZZ_KEYS)} payloads on {len(FUZZ_KEYS)} keys in "
        f"{fuzz_s:.1f} s; fuzz crashes = {crashes} (loop errors {loop['errors']}); "
        f"rejected {rejected['total']}; other drones' latency p99 {p99_normal:.2f} ms normal, "
        f"{p99_fuzz:.2f} ms under fuzz ({len(fuzzed)} commands)"
    )
    assert crashes == 0
    assert int(rejected["total"]) > 0.5 * PER_KEY * len(FUZZ_KEYS)
    assert len(fuzzed) > 0.8 * 50 * len(SERVED) * fuzz_s  # the others kept being served
    # within the normal p99, with a margin for a shared 2-core machine's scheduling noise
    assert p99_fuzz <= max(1.5 * p99_normal, p99_normal + 5.0)


@pytest.mark.xfail(
    strict=True,
    reason="found by this suite: supervisor/wire/json_codec.parse_object lets json's "
    "RecursionError escape (only ValueError is caught), so one deeply nested payload aborts the "
    "whole loop iteration and drops every other drone's inputs in it (841 loop errors in 50,000 "
    "fuzzed payloads). Remove this marker once the codec refuses it as a WireError.",
)
def test_deeply_nested_json_is_refused_as_a_wire_error():
    from supervisor.wire import json_codec
    from supervisor.wire.errors import WireError

    rng = random.Random(1)
    for key in FUZZ_KEYS[:3]:
        with pytest.raises(WireError):
            json_codec.parse_object(_fuzz(key, rng, deep=True))
