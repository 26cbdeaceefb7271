"""10,000 fuzzed payloads on every input key of a live supervisor (`fleetsafe run`): no crash,
and the other drones' command-to-limited-command latency stays within its normal p99.

The fuzz comes from its own process (`fuzz_publisher.py`), in rounds alternating with normal
windows, so that load from elsewhere on the machine falls on both alike. "Within its normal
p99": the share of the other drones' commands answered later than the normal windows' p99 stays
near the 1 % it is by definition without fuzz (2.7–4.3 % measured on this shared 2-core
machine, the fuzzer and router included; at most 8 % allowed; a systematic delay puts tens of
per cent there, and the codec bug below took the others to half their rate).
"""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from supervisor.wire import keys
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.fuzz_payloads import FUZZ_KEYS, ROS_TARGET, TARGET, fuzz
from tests.faults.rig import DroneSide, write_fleet

PER_KEY = 10_000
SERVED = ["d2", "d3", "d4", "d5"]
MS = 1_000_000
ROUNDS = 5
NORMAL_S = 1.5
PUBLISHER = Path(__file__).with_name("fuzz_publisher.py")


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
    fuzzer = Proc([str(PUBLISHER), "--connect", endpoint, "--per-key", str(PER_KEY),
                   "--rounds", str(ROUNDS)], tmp_path / "fuzzer.log", stdin=True)  # fmt: skip
    try:
        sup.next_line(lambda s: "ready" in s, 90.0)
        fuzzer.next_line(lambda s: s == "ready", 30.0)
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, SERVED).start()
            try:
                assert wait_for(lambda: all(len(side.accepted(d)) > 10 for d in SERVED), 20.0)
                normal_windows, fuzz_windows = [], []
                sent = 0
                for _ in range(ROUNDS):
                    t0 = time.monotonic_ns()
                    time.sleep(NORMAL_S)
                    t1 = time.monotonic_ns()
                    assert fuzzer.popen.stdin is not None
                    fuzzer.popen.stdin.write("go\n")
                    fuzzer.popen.stdin.flush()
                    sent += int(fuzzer.next_line(lambda s: s.startswith("done"), 60.0).split()[1])
                    t2 = time.monotonic_ns()
                    normal_windows.append((t0, t1))
                    fuzz_windows.append((t1, t2))
                time.sleep(0.5)
                status = _status(session, "sup-x")
            finally:
                side.close()
        normal = np.concatenate([side.latencies_ms(SERVED, a, b) for a, b in normal_windows])
        fuzzed = np.concatenate([side.latencies_ms(SERVED, a, b) for a, b in fuzz_windows])
        fuzz_s = sum(b - a for a, b in fuzz_windows) / 1e9
        alive = sup.popen.poll() is None
    finally:
        if fuzzer.popen.stdin is not None:
            fuzzer.popen.stdin.close()
        fuzzer_code = fuzzer.popen.wait(timeout=10.0)
        code = sup.stop()
        router.stop()
    loop, rejected, received = status["loop"], status["rejected"], status["received"]
    assert isinstance(loop, dict) and isinstance(rejected, dict) and isinstance(received, dict)
    p99_normal, p99_fuzz = np.percentile(normal, 99), np.percentile(fuzzed, 99)
    late = float(np.mean(fuzzed > p99_normal))
    crashes = int(not alive) + int(code != 0) + int(fuzzer_code != 0) + int(loop["errors"])
    handled = int(rejected["total"]) + int(loop.get("inbox_superseded", 0))
    print(
        f"\nfuzz: {sent} payloads on {len(FUZZ_KEYS)} keys in {fuzz_s:.1f} s; "
        f"fuzz crashes = {crashes} (loop errors {loop['errors']}); {rejected['total']} rejected, "
        f"{loop.get('inbox_superseded')} superseded unread; other drones: p99 "
        f"{p99_normal:.2f} ms normal, {p99_fuzz:.2f} ms under fuzz, {late:.1%} of "
        f"{len(fuzzed)} commands later than the normal p99"
    )
    assert sent == PER_KEY * len(FUZZ_KEYS)
    assert crashes == 0
    assert sum(int(v) for v in received.values()) >= 0.9 * sent  # the fuzz reached it
    assert handled > 0.5 * sent  # refused or superseded, never applied as valid
    assert len(fuzzed) > 0.8 * 50 * len(SERVED) * fuzz_s  # the others kept being served
    # by definition 1 % of normal commands exceed the normal p99; allow noise of a shared
    # 2-core machine on top, not a systematic delay
    assert late <= 0.08


def test_deeply_nested_json_is_refused_as_a_wire_error():
    """Found by this suite: json's RecursionError escaped the codec, so one deeply nested
    payload aborted a whole loop iteration and dropped every other drone's inputs in it (841
    loop errors in 50,000 payloads). Fixed in the codec; kept as a regression test."""
    from supervisor.wire import json_codec
    from supervisor.wire.errors import WireError

    rng = random.Random(1)
    for key in FUZZ_KEYS[:3]:
        with pytest.raises(WireError):
            json_codec.parse_object(fuzz(key, rng, deep=True))
