"""A detector frozen with SIGSTOP: within the source's timeout every drone gets the force cap
(a person may be anywhere that source covers), never "no limit": in the caps, and in the
commands each drone's shim actually accepted (real key, MAC and TTL checks)."""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest
import zenoh

from supervisor.shim import envelope as env
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for
from tests.faults.rig import DroneSide, start_shard, write_fleet

DRONES = ["d1", "d2", "d3"]
TIMEOUT_S = 0.5
HEARTBEAT_S = 0.1
TICK_S = 0.02
MS = 1_000_000


def _stale_force(body: dict[str, object]) -> bool:
    flags = body.get("flags")
    return isinstance(flags, list) and "source_stale" in flags and body.get("binding") == "force"


@pytest.mark.slow
def test_sigstop_detector_gives_force_caps_within_its_timeout(tmp_path: Path):
    fleet = write_fleet(tmp_path, DRONES, source_timeout_s=TIMEOUT_S)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = start_router(tmp_path, port)
    shard = start_shard(tmp_path, fleet, "sup-1", endpoint)
    detector = Proc(
        [
            str(Path(__file__).with_name("detector.py")),
            "--connect",
            endpoint,
            "--rate-hz",
            str(1 / HEARTBEAT_S),
        ],
        tmp_path / "detector.log",
    )
    try:
        shard.next_event("ready", 90.0)
        detector.next_line(lambda s: s == "ready", 20.0)
        with zenoh.open(client(endpoint)) as session:
            side = DroneSide(
                session, tmp_path, DRONES, velocity_mps=(4.0, 0.0, 0.0), detector=False
            ).start()
            try:

                def caps_after(t_ns: int, drone: str) -> list[tuple[int, dict[str, object]]]:
                    with side.lock:
                        return [(t, b) for t, b in side.logs[drone].caps if t > t_ns]

                # with the detector alive: caps flow, not stale
                t0 = time.monotonic_ns()
                assert wait_for(lambda: all(caps_after(t0, d) for d in DRONES), 10.0)
                time.sleep(1.0)
                t_ok = time.monotonic_ns() - 500 * MS
                assert not any(_stale_force(b) for d in DRONES for _, b in caps_after(t_ok, d))
                t_stop = time.monotonic_ns()
                detector.signal(signal.SIGSTOP)
                assert wait_for(
                    lambda: all(
                        any(_stale_force(b) for _, b in caps_after(t_stop, d)) for d in DRONES
                    ),
                    3.0,
                )
                firsts = [
                    next(t for t, b in caps_after(t_stop, d) if _stale_force(b)) for d in DRONES
                ]
                sample = next(b for _, b in caps_after(t_stop, DRONES[0]) if _stale_force(b))
                time.sleep(0.6)  # the drones keep flying on the stale source
                t_end = time.monotonic_ns()
                with side.lock:
                    applied = {
                        d: [
                            (t, c)
                            for t, c in zip(
                                (t for t, _ in side.logs[d].accepted),
                                side.logs[d].accepted_commands,
                                strict=True,
                            )
                        ]
                        for d in DRONES
                    }
            finally:
                side.close()
    finally:
        for p in (detector, shard, router):
            p.stop()
    worst_ms = (max(firsts) - t_stop) / MS
    bound_ms = (TIMEOUT_S + HEARTBEAT_S + 2 * TICK_S) * 1000 + 100  # + scheduling slack
    print(
        f"\nSIGSTOP detector (timeout {TIMEOUT_S * 1000:.0f} ms): force caps on every drone "
        f"after {worst_ms:.0f} ms (cap {sample['cap_mps']:.2f} m/s); bound {bound_ms:.0f} ms"
    )
    assert worst_ms <= bound_ms
    caps = sample["caps_mps"]
    assert isinstance(caps, dict) and sample["cap_mps"] == caps["force"] > 0.0
    force_cap = float(caps["force"])  # type: ignore[arg-type]
    for d, first in zip(DRONES, firsts, strict=True):
        speeds_before = [_speed(c) for t, c in applied[d] if t_ok <= t < t_stop]
        # alive detector, nobody seen: the drones flew faster than the force cap...
        assert speeds_before and min(speeds_before) > force_cap, (d, speeds_before[:5])
        # ... and once the source was stale, every command the shim accepted (after the first
        # stale caps and one decision in flight) was within the force cap, and said why
        after = [c for t, c in applied[d] if first + 2 * TICK_S * 1e9 < t <= t_end]
        assert len(after) >= 10, (d, len(after))
        assert all(_speed(c) <= force_cap + 1e-9 for c in after), (d, after[:3])
        assert all(c.binding == "force" and c.cap_mps <= force_cap for c in after)


def _speed(c: env.LimitedCommand) -> float:
    return math.hypot(*c.velocity_mps)
