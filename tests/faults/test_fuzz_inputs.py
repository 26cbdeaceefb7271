"""Fuzzed payloads on every input key of a live supervisor (`fleetsafe run --record`): no crash,
every fuzzed payload refused with a reason or superseded by a newer one on its key (never
applied), and the other drones served as well as during a control round of as many valid
payloads from the same extra client, in the same run.

The extra client (`fuzz_publisher.py`, its own process) alternates control rounds (valid
payloads on the same keys, at the same pace) and fuzzed rounds, with quiet windows between
them, so that load from elsewhere on the machine falls on both alike. What happened to each
payload is read from the supervisor's own compliance log: an input record on its key, or its
entry in a `Poses` or `Commands` record (applied),
a `Rejected` record on its key with the reason (refused), or neither: replaced in the inbox by
a newer input on the same key before the loop read it, which the supervisor counts as
`inbox_superseded` (checked against that counter, round by round).
"""

from __future__ import annotations

import random
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zenoh

from replay.reader import LogReader
from supervisor.recording import schemas
from supervisor.recording.encoding import REJECTED_TOPIC
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.fuzz_payloads import FUZZ_KEYS, ROS_TARGET, TARGET, fuzz
from tests.faults.rig import DroneSide, write_fleet
from tests.faults.rig import status as status_of

PER_KEY = 6_000  # fuzzed payloads per key (and as many valid ones in the control rounds)
ROUNDS = 3
SERVED = ["d2", "d3", "d4", "d5"]
QUIET_S = 0.7
LOST_MAX_FRACTION = 0.005  # of every input put: what the transport may shed (measured: 0-0.06 %)
PUBLISHER = Path(__file__).with_name("fuzz_publisher.py")
INPUT_SCHEMAS = {"Pose": schemas.PoseMsg, "VelocityCommand": schemas.VelocityCommandMsg}
INPUT_SCHEMAS["Detections"] = schemas.DetectionsMsg
RUN_SCHEMAS = {"Commands": schemas.CommandsMsg, "Poses": schemas.PosesMsg}


def _iterations_pass(session: zenoh.Session, n: int, timeout_s: float = 20.0) -> bool:
    """Until the supervisor's loop has run `n` more iterations (each first polls its rings)."""
    i0 = _loop(status_of(session))["iterations"]
    return wait_for(lambda: _loop(status_of(session))["iterations"] >= i0 + n, timeout_s, 0.05)


def _loop(status: dict[str, object]) -> dict[str, int]:
    loop = status["loop"]
    assert isinstance(loop, dict)
    return loop


class _Outcomes:
    """Per round and key, from the log: applied inputs, and refusals with their reasons."""

    def __init__(self, log_dir: Path, windows: list[tuple[str, int, int]]) -> None:
        self.windows = windows
        self.applied: Counter[tuple[int, str]] = Counter()
        self.refused: Counter[tuple[int, str]] = Counter()
        self.reasonless = 0
        self.dropped_by_recorder = 0
        fuzz_keys = set(FUZZ_KEYS)
        for path in sorted(log_dir.glob("*.mcap")):
            with open(path, "rb") as f:
                for m in LogReader(f).messages():
                    if m.topic == REJECTED_TOPIC:
                        r = schemas.RejectedMsg.FromString(m.data)
                        if r.key in fuzz_keys:
                            self.refused[(self._round(r.recv_ns), r.key)] += 1
                            self.reasonless += not r.reason
                    elif (cls := INPUT_SCHEMAS.get(m.schema.rsplit(".", 1)[-1])) is not None:
                        msg = cls.FromString(m.data)
                        if msg.key in fuzz_keys:
                            self.applied[(self._round(msg.recv_ns), msg.key)] += 1
                    elif (run_cls := RUN_SCHEMAS.get(m.schema.rsplit(".", 1)[-1])) is not None:
                        run = run_cls.FromString(m.data)  # a run of applied inputs, as columns
                        for key, recv_ns in zip(run.key, run.recv_ns, strict=True):
                            if key in fuzz_keys:
                                self.applied[(self._round(recv_ns), key)] += 1
                    elif m.topic == "/fleetsafe/checkpoint":
                        cp = schemas.CheckpointMsg.FromString(m.data)
                        self.dropped_by_recorder = max(self.dropped_by_recorder, cp.dropped_total)

    def _round(self, recv_ns: int) -> int:
        for k, (_, a, b) in enumerate(self.windows):
            if a <= recv_ns <= b:
                return k
        return -1  # outside every round: nobody else publishes on these keys


@pytest.mark.slow
def test_fuzzed_inputs_are_refused_or_superseded_and_delay_no_one(tmp_path: Path):
    fleet = write_fleet(tmp_path, [TARGET, *SERVED], ros=[ROS_TARGET])
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = start_router(tmp_path, port)
    logs = tmp_path / "logs"
    sup = Proc(
        ["-m", "supervisor.cli", "run", "--config", str(fleet), "--connect", endpoint,
         "--record", str(logs)],
        tmp_path / "supervisor.log",
    )  # fmt: skip
    fuzzer = Proc([str(PUBLISHER), "--connect", endpoint, "--per-key", str(PER_KEY),
                   "--rounds", str(ROUNDS)], tmp_path / "fuzzer.log", stdin=True)  # fmt: skip
    windows: list[tuple[str, int, int]] = []  # (kind, wall start, wall end + drain) per round
    mono: dict[str, list[tuple[int, int]]] = {"quiet": [], "valid": [], "fuzz": []}
    superseded: list[int] = []  # the supervisor's inbox_superseded over each round
    sent = 0
    put_by_fuzzer = put_by_side = 0  # every input put, by the extra client and the drones
    try:
        sup.next_line(lambda s: "ready" in s, 90.0)
        fuzzer.next_line(lambda s: s == "ready", 60.0)
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(session, tmp_path, SERVED).start()
            try:
                assert wait_for(lambda: all(len(side.accepted(d)) > 10 for d in SERVED), 20.0)
                for kind in ["valid", "fuzz"] * ROUNDS:
                    t0 = time.monotonic_ns()
                    time.sleep(QUIET_S)
                    mono["quiet"].append((t0, time.monotonic_ns()))
                    before = _loop(status_of(session))["inbox_superseded"]
                    w0, t1 = time.time_ns(), time.monotonic_ns()
                    assert fuzzer.popen.stdin is not None
                    fuzzer.popen.stdin.write(f"{kind}\n")
                    fuzzer.popen.stdin.flush()
                    n = int(fuzzer.next_line(lambda s: s.startswith("done"), 60.0).split()[1])
                    mono[kind].append((t1, time.monotonic_ns()))
                    time.sleep(0.3)  # the last of the round on its way to the supervisor
                    # ... and taken from the rings: two more loop iterations (each polls first)
                    assert _iterations_pass(session, 2)
                    windows.append((kind, w0, time.time_ns()))
                    superseded.append(_loop(status_of(session))["inbox_superseded"] - before)
                    sent += n if kind == "fuzz" else 0
                    put_by_fuzzer += n
                status = status_of(session)
                with side.lock:
                    put_by_side = side.published
            finally:
                side.close()
        lat = {
            k: np.concatenate([side.latencies_ms(SERVED, a, b) for a, b in w])
            for k, w in mono.items()
        }
        fuzz_s = sum(b - a for a, b in mono["fuzz"]) / 1e9
        alive = sup.popen.poll() is None
    finally:
        if fuzzer.popen.stdin is not None:
            fuzzer.popen.stdin.close()
        fuzzer_code = fuzzer.popen.wait(timeout=10.0)
        code = sup.stop()
        router.stop()
    loop = _loop(status)
    crashes = int(not alive) + int(code != 0) + int(fuzzer_code != 0) + int(loop["errors"])
    out = _Outcomes(logs, windows)
    per_round = PER_KEY // ROUNDS
    rows = []
    for k, (kind, _, _) in enumerate(windows):
        applied = sum(out.applied[(k, key)] for key in FUZZ_KEYS)
        refused = sum(out.refused[(k, key)] for key in FUZZ_KEYS)
        unread = per_round * len(FUZZ_KEYS) - applied - refused
        rows.append((kind, applied, refused, unread, superseded[k]))
    pct = {k: np.percentile(v, [50, 90, 99]) for k, v in lat.items()}
    fmt = {k: "/".join(f"{x:.2f}" for x in v) for k, v in pct.items()}
    fz = [r for r in rows if r[0] == "fuzz"]
    print(
        f"\nfuzz: {sent} payloads on {len(FUZZ_KEYS)} keys in {fuzz_s:.1f} s; crashes = "
        f"{crashes}; refused {sum(r[2] for r in fz)} (with a reason), superseded unread "
        f"{sum(r[3] for r in fz)}, applied {sum(r[1] for r in fz)}; per round (kind, applied, "
        f"refused, superseded, inbox_superseded counter): {rows}; other drones' latency "
        f"p50/p90/p99 ms: quiet {fmt['quiet']}, control {fmt['valid']}, fuzz {fmt['fuzz']}"
    )
    assert sent == PER_KEY * len(FUZZ_KEYS)
    assert crashes == 0
    assert out.dropped_by_recorder == 0 and loop["inbox_dropped"] == 0  # the accounting is whole
    outside = sum(out.applied[(-1, key)] + out.refused[(-1, key)] for key in FUZZ_KEYS)
    assert outside == 0 and out.reasonless == 0  # every refusal says why
    # What never reached the supervisor's inbox: every input put minus every input it received.
    # The publishers' congestion control is DROP, so the transport may shed a few of a flood
    # before the service sees them (uncounted by zenoh); measured here, not assumed away.
    received = status["received"]
    assert isinstance(received, dict)
    put_total = put_by_fuzzer + put_by_side
    lost = put_total - sum(received.values())
    got = sum(received.values())
    print(f"inputs put {put_total}, received {got}: {lost} lost before the inbox")
    assert 0 <= lost <= LOST_MAX_FRACTION * put_total, (lost, put_total)
    for kind, _applied, _refused, unread, counted in rows:
        # superseded, and counted as such, or among the few lost before the inbox
        assert 0 <= unread <= counted + lost, (kind, unread, counted, lost)
    assert sum(r[3] for r in rows) <= sum(r[4] for r in rows) + lost, (rows, lost)
    for kind, applied, refused, _unread, _counted in rows:
        if kind == "fuzz":
            assert applied == 0  # never applied: refused with a reason, or superseded
            assert refused > 0
        else:  # the control: valid payloads are applied (or superseded), never refused
            assert refused == 0 and applied > 0
    # the others kept being served at their rate through the fuzz
    assert len(lat["fuzz"]) > 0.8 * 50 * len(SERVED) * fuzz_s
    # no systematic delay: served as promptly under fuzz as under the control's valid payloads
    # (the same client, pace and keys); a delay of the loop by the fuzz shifts the median
    p50_control, p50_fuzz = pct["valid"][0], pct["fuzz"][0]
    assert p50_fuzz <= max(1.5 * p50_control, p50_control + 2.0), (fmt, rows)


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
