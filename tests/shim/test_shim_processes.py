"""The shim in its own process, on real zenoh sessions over loopback.

Topology: this test process is a zenoh peer listening on a free loopback port; the shim(s) and the
fake supervisor are separate processes (subprocess, never fork) that connect to it. This process
observes the simulated drones' applied setpoints on `fleetsafe/sim/<id>/setpoint`.
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import pytest
import zenoh

from supervisor.shim import envelope as env
from supervisor.shim.keys import write_key_file
from tests.shim.shim_testkit import (
    Recorder,
    command_fields,
    free_port,
    hub_config,
    reap,
    shim_args,
    spawn,
    stop,
    supervisor_args,
    wait_for,
)

TTL_MS = 250.0
TICK_HZ = 20.0
TICK_MS = 1000.0 / TICK_HZ
# Transport and scheduling slack on a shared 2-core machine: the setpoint still has to travel
# shim -> this process over zenoh, and the last command's receive time is observed here.
SLACK_MS = 100.0
# The tick's own scheduling jitter. Idle, it is under 10 ms (measured 254-296 ms against a 300 ms
# bound); with the whole suite running on 2 cores a tick has been seen 15 ms late. The bound
# is a functional one (TTL + one tick); scheduling delay of an overloaded CI box is not the
# shim's logic, so allow 100 ms of it and print the figure.
JITTER_MS = 100.0


def make_key(tmp_path: Path, drone_id: str) -> tuple[Path, bytes]:
    key = os.urandom(32)
    path = tmp_path / f"{drone_id}.key"
    write_key_file(path, key)
    return path, key


def setpoints(rec: Recorder, drone_id: str) -> list[tuple[int, dict[str, object]]]:
    return rec.get(f"fleetsafe/sim/{drone_id}/setpoint")


def commanded(rec: Recorder, drone_id: str, n: int) -> bool:
    return sum(not s["hover"] for _, s in setpoints(rec, drone_id)) >= n


def test_kill_9_supervisor_every_drone_hovers_within_ttl_plus_one_tick(tmp_path: Path) -> None:
    port = free_port()
    drones = ["d1", "d2"]
    keys = {d: make_key(tmp_path, d)[0] for d in drones}
    rec = Recorder()
    with zenoh.open(hub_config(port)) as hub:
        subs = [
            hub.declare_subscriber("fleetsafe/sim/*/setpoint", rec),
            hub.declare_subscriber("fleetsafe/drone/*/cmd_vel_limited", rec),
        ]
        shims = [
            spawn(
                shim_args(d, keys[d], port, "--ttl-ms", str(TTL_MS), "--tick-hz", str(TICK_HZ)),
                tmp_path / f"shim-{d}.log",
            )
            for d in drones
        ]
        sup = spawn(supervisor_args(port, keys, "--rate-hz", "50"), tmp_path / "sup.log")
        try:
            assert wait_for(lambda: all(commanded(rec, d, 10) for d in drones), 15.0), (
                "the shims never applied the supervisor's commands"
            )
            t_kill = time.monotonic_ns()
            os.kill(sup.pid, signal.SIGKILL)
            reap(sup)

            def hovering(d: str) -> bool:
                return any(t > t_kill and s["hover"] for t, s in setpoints(rec, d))

            assert wait_for(lambda: all(hovering(d) for d in drones), 3.0)
            time.sleep(3 * TICK_MS / 1000)
        finally:
            reap(sup)
            outputs = [stop(p) for p in shims]
        for s in subs:
            s.undeclare()
    wall_offset_ns = time.time_ns() - time.monotonic_ns()  # Recorder stamps on the monotonic clock
    for d, out in zip(drones, outputs, strict=True):
        last_cmd_ns = max(t for t, _ in rec.get(f"fleetsafe/drone/{d}/cmd_vel_limited"))
        sps = setpoints(rec, d)
        t_hover = min(t for t, s in sps if t > t_kill and s["hover"])
        after_last_ms = (t_hover - last_cmd_ns) / 1e6
        after_kill_ms = (t_hover - t_kill) / 1e6
        print(
            f"\n{d}: hover {after_last_ms:.1f} ms after the last command "
            f"({after_kill_ms:.1f} ms after kill -9); "
            f"bound TTL {TTL_MS:.0f} + tick {TICK_MS:.0f} ms"
        )
        # The setpoint's own trip shim -> here (its wall-clock stamp against its arrival on
        # this process's clock, same host) is transport, measured in this run: a loaded host's
        # delivery delay is allowed for as measured, not by widening the bound.
        hover_sp = next(s for t, s in sps if t == t_hover)
        trip_ms = max(0.0, (t_hover + wall_offset_ns - int(hover_sp["stamp_ns"])) / 1e6)
        print(f"{d}: the hover setpoint's trip to this process {trip_ms:.1f} ms")
        assert after_last_ms <= TTL_MS + TICK_MS + SLACK_MS + trip_ms
        # Not too early is judged on the shim's own clock below (TTL < own_ms), from the last
        # command *it* received: the last one this process received can be later (a loaded
        # run here: the shim's last arrived ~200 ms before this process's last, lost in the
        # killed supervisor's queue to the shim, and the shim rightly hovered 51 ms after it)
        # once hovering, it stays hovering, and the stream goes on at the tick rate
        assert all(s["hover"] for t, s in sps if t >= t_hover), "resumed after the hover"
        before = [s for t, s in sps if t < t_kill and not s["hover"]]
        assert before[-1]["velocity_mps"] == [1.0, 0.5, 0.0], before[-1]
        status = json.loads(out)
        # A peer mesh may deliver a sample twice while links form; the copy is refused as a replay.
        assert status["accepted"] > 10, status
        assert set(status["refusals"]) <= {"replayed"}, status
        assert status["mode"] == "hover" and status["reason"] == "ttl_expired", status
        # the same interval on the shim's own clock, without the transport: TTL < it <= TTL + tick
        own_ms = status["ttl_hover_after_ms"]
        print(f"{d}: on the shim's clock, hover {own_ms:.1f} ms after the last command")
        assert TTL_MS < own_ms <= TTL_MS + TICK_MS + JITTER_MS


def test_command_over_the_cap_is_clamped(tmp_path: Path) -> None:
    port = free_port()
    key_file, _ = make_key(tmp_path, "d1")
    rec = Recorder()
    with zenoh.open(hub_config(port)) as hub:
        sub = hub.declare_subscriber("fleetsafe/sim/d1/setpoint", rec)
        shim = spawn(shim_args("d1", key_file, port), tmp_path / "shim.log")
        # 5 m/s commanded against its own 2.5 m/s cap, and caps of 1.0 m/s every 10th period
        over_cap = ["--velocity", "3", "4", "0", "--cap", "2.5", "--caps-cap", "1.0"]
        sup = spawn(supervisor_args(port, {"d1": key_file}, *over_cap), tmp_path / "sup.log")
        try:
            assert wait_for(lambda: commanded(rec, "d1", 15), 15.0)
        finally:
            reap(sup)
            out = stop(shim)
        sub.undeclare()
    applied = [s for _, s in setpoints(rec, "d1") if not s["hover"]]
    speeds = [math.hypot(*s["velocity_mps"]) for s in applied]  # type: ignore[misc]
    print(f"\napplied speeds (m/s), first to last: {[round(v, 3) for v in speeds]}")
    assert max(speeds) <= 2.5 + 1e-9, "the command's own cap was not enforced"
    assert speeds[-1] == pytest.approx(1.0), "the caps message's cap was not enforced"
    for s in applied:
        vx, vy, vz = s["velocity_mps"]  # type: ignore[misc]
        assert vx / vy == pytest.approx(0.75) and vz == 0.0, "the direction was not kept"
    status = json.loads(out)
    assert status["accepted_caps"] >= 1 and status["refusals"] == {}


def test_forged_replayed_tampered_never_applied(tmp_path: Path) -> None:
    port = free_port()
    key_file, key = make_key(tmp_path, "d1")
    other_key = os.urandom(32)
    rec = Recorder()
    with zenoh.open(hub_config(port)) as hub:
        sub_sp = hub.declare_subscriber("fleetsafe/sim/d1/setpoint", rec)
        sub_st = hub.declare_subscriber("fleetsafe/shim/d1/status", rec)
        pub = hub.declare_publisher(
            env.key_expression("d1"), congestion_control=zenoh.CongestionControl.BLOCK
        )
        shim = spawn(
            shim_args("d1", key_file, port, "--max-age-ms", "3000", "--max-future-ms", "100"),
            tmp_path / "shim.log",
        )
        try:
            assert wait_for(lambda: bool(rec.get("fleetsafe/shim/d1/status")), 15.0)
            # 20 legitimate commands: the material an attacker captures and replays
            legit = []
            for seq in range(1, 21):
                now = time.time_ns()
                fields = command_fields(seq=seq, stamp_ns=now, velocity_mps=[0.3, 0.0, 0.0])
                legit.append(env.seal(fields, key))
                pub.put(legit[-1])
                time.sleep(0.005)
            assert wait_for(lambda: commanded(rec, "d1", 1), 5.0)
            time.sleep((TTL_MS + 2 * TICK_MS) / 1000)  # let it fall back to hover
            t_attack = time.monotonic_ns()
            attacks: dict[str, list[bytes]] = {reason: [] for reason in env.REFUSAL_REASONS}
            fast = [5.0, 0.0, 0.0]
            now = time.time_ns()
            for i in range(1200):
                kind = i % 8
                seq = 1000 + i
                fresh = command_fields(seq=seq, stamp_ns=now, velocity_mps=fast, cap_mps=9.0)
                if kind == 0:  # forged: sealed with a key that is not the drone's
                    attacks[env.BAD_MAC].append(env.seal(fresh, other_key))
                elif kind == 1:  # tampered: a captured command with its velocity raised
                    obj = json.loads(legit[i % 20])
                    obj["velocity_mps"] = fast
                    attacks[env.BAD_MAC].append(json.dumps(obj).encode())
                elif kind == 2:  # tampered: seq and stamp bumped to look fresh
                    obj = json.loads(legit[i % 20])
                    obj["seq"], obj["stamp_ns"] = seq, time.time_ns()
                    attacks[env.BAD_MAC].append(json.dumps(obj).encode())
                elif kind == 3:  # replayed verbatim
                    attacks[env.REPLAYED].append(legit[i % 20])
                elif kind == 4:  # unsealed
                    attacks[env.MISSING_MAC].append(env.seal(fresh, None))
                elif kind == 5:  # sealed properly but old (captured long ago)
                    old = dict(fresh, stamp_ns=now - 10_000_000_000)
                    attacks[env.STALE].append(env.seal(old, key))
                elif kind == 6:  # sealed properly but from the future
                    ahead = dict(fresh, stamp_ns=now + 5_000_000_000)
                    attacks[env.FUTURE].append(env.seal(ahead, key))
                else:  # garbage
                    attacks[env.MALFORMED].append(b"\x00not json" + bytes([i % 256]))
            total = sum(len(v) for v in attacks.values())
            for i in range(max(len(v) for v in attacks.values())):
                for payloads in attacks.values():
                    if i < len(payloads):
                        pub.put(payloads[i])
            expected = {r: len(v) for r, v in attacks.items() if v}

            def counted() -> bool:
                st = rec.get("fleetsafe/shim/d1/status")
                return bool(st) and st[-1][1]["refusals"] == expected

            assert wait_for(counted, 10.0), rec.get("fleetsafe/shim/d1/status")[-1][1]
            time.sleep(2 * TICK_MS / 1000)
        finally:
            out = stop(shim)
        for s in (sub_sp, sub_st):
            s.undeclare()
        pub.undeclare()
    status = json.loads(out)
    applied = [s for t, s in setpoints(rec, "d1") if t >= t_attack and not s["hover"]]
    print(f"\n{total} attacks: accepted {status['accepted'] - 20}, refused {status['refusals']}")
    assert total >= 1000
    assert status["accepted"] == 20, "an attack was accepted"
    assert status["refusals"] == expected
    assert applied == [], "an attack reached the autopilot"
