"""The shim against the real supervisor service (`fleetsafe run`), each in its own process.

This process is the zenoh hub and plays the planner: pose and velocity commands for d1 at 50 Hz,
far faster than any force cap. No detection source is configured, so a person may be anywhere:
the supervisor caps d1 at its force cap and seals its limited commands and caps with d1's key;
the shim must accept both, apply nothing faster than that cap, and hover within TTL + one tick
of the supervisor's kill -9 (the tick as long as the longest one measured in the same run).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import zenoh

from supervisor.shim.keys import write_key_file
from tests.shim.shim_testkit import (
    Recorder,
    free_port,
    hub_config,
    reap,
    shim_args,
    spawn,
    stop,
    wait_for,
)

TTL_MS = 250.0
COMMANDED_MPS = 6.0  # above the platform's and the force cap: the cap binds every command


def planner(hub: zenoh.Session, halt: threading.Event) -> None:
    pose = hub.declare_publisher("fleetsafe/drone/d1/pose")
    cmd = hub.declare_publisher("fleetsafe/drone/d1/cmd_vel")
    try:
        while not halt.is_set():
            now = time.time_ns()
            pose.put(
                json.dumps(
                    {
                        "stamp_ns": now,
                        "position_m": [2.0, 2.0, 1.5],
                        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
                        "velocity_mps": [0.4, 0.0, 0.0],
                    }
                )
            )
            cmd.put(json.dumps({"stamp_ns": now, "velocity_mps": [COMMANDED_MPS, 0.0, 0.0]}))
            halt.wait(0.02)
    finally:
        pose.undeclare()
        cmd.undeclare()


def test_real_supervisor_kill_9_and_sealed_caps(tmp_path: Path) -> None:
    hub_port, sup_port = free_port(), free_port()
    key_file = tmp_path / "d1.key"
    write_key_file(key_file, os.urandom(32))
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(
        'supervisor_id = "sup-test"\npolicy = "default"\n'
        f'[[drones]]\nid = "d1"\nairframe = "cognifly-carbon"\nkey_file = "{key_file}"\n'
    )
    rec = Recorder()
    halt = threading.Event()
    with zenoh.open(hub_config(hub_port)) as hub:
        subs = [
            hub.declare_subscriber("fleetsafe/sim/d1/setpoint", rec),
            hub.declare_subscriber("fleetsafe/drone/d1/cmd_vel_limited", rec),
            hub.declare_subscriber("fleetsafe/drone/d1/caps", rec),
        ]
        shim = spawn(shim_args("d1", key_file, hub_port), tmp_path / "shim.log")
        sup = spawn(
            [
                *("-m", "supervisor.cli", "run", "--config", str(fleet)),
                *(
                    "--listen",
                    f"tcp/127.0.0.1:{sup_port}",
                    "--connect",
                    f"tcp/127.0.0.1:{hub_port}",
                ),
                *("--log-level", "WARNING"),
            ],
            tmp_path / "sup.log",
        )
        thread = threading.Thread(target=planner, args=(hub, halt), daemon=True)
        thread.start()
        try:

            def applied() -> list[dict[str, object]]:
                return [s for _, s in rec.get("fleetsafe/sim/d1/setpoint") if not s["hover"]]

            ok = wait_for(lambda: len(applied()) >= 10, 30.0)
            assert ok, (tmp_path / "sup.log").read_text()[-2000:] + (
                tmp_path / "shim.log"
            ).read_text()
            t_kill = time.monotonic_ns()
            os.kill(sup.pid, signal.SIGKILL)
            reap(sup)
            assert wait_for(
                lambda: any(
                    t > t_kill and s["hover"] for t, s in rec.get("fleetsafe/sim/d1/setpoint")
                ),
                3.0,
            )
            time.sleep(0.1)
        finally:
            halt.set()
            thread.join(2)
            reap(sup)
            out = stop(shim)
        for s in subs:
            s.undeclare()
    limited = rec.get("fleetsafe/drone/d1/cmd_vel_limited")
    caps = rec.get("fleetsafe/drone/d1/caps")
    force_caps = {m["caps_mps"]["force"] for _, m in caps}
    assert len(force_caps) == 1, force_caps  # one airframe, one region, no person: one force cap
    (force_cap,) = force_caps
    assert 0.0 < force_cap < COMMANDED_MPS
    assert all(m["cap_mps"] <= force_cap for _, m in limited)
    before_kill = [(t, s) for t, s in rec.get("fleetsafe/sim/d1/setpoint") if t < t_kill]
    speeds = [math.hypot(*s["velocity_mps"]) for _, s in before_kill if not s["hover"]]
    assert speeds and max(speeds) <= force_cap + 1e-9  # what the drone applied, not just caps
    assert max(speeds) >= 0.99 * min(m["cap_mps"] for _, m in limited)  # capped, not stopped
    # the control: the longest interval between two setpoints the shim sent while served
    tick_gap_ms = max(b[0] - a[0] for a, b in itertools.pairwise(before_kill)) / 1e6
    t_hover, hover = min(
        ((t, s) for t, s in rec.get("fleetsafe/sim/d1/setpoint") if t > t_kill and s["hover"]),
        key=lambda e: e[0],
    )
    last_ns = max(t for t, _ in limited)
    after_last_ms = (t_hover - last_ns) / 1e6
    status = json.loads(out)
    own_ms = status["ttl_hover_after_ms"]
    # split where the shim is (CLOCK_MONOTONIC and the wall clock are each one clock for every
    # process on this host): the last command's trip to the shim, the hover's back from it
    to_shim_ms = (status["ttl_hover_from_ns"] - last_ns) / 1e6
    from_shim_ms = (rec.wall_ns(t_hover) - hover["stamp_ns"]) / 1e6
    shim_part_ms = after_last_ms - to_shim_ms - from_shim_ms
    print(
        f"\nreal supervisor: {len(limited)} sealed limited commands, {status['accepted_caps']} "
        f"sealed caps accepted, applied speeds up to {max(speeds):.3f} m/s (force cap "
        f"{force_cap:.3f}); after kill -9 hover {after_last_ms:.1f} ms after the last command "
        f"({own_ms:.1f} ms on the shim's clock; the command's trip to the shim "
        f"{to_shim_ms:.1f} ms, the hover's back {from_shim_ms:.1f} ms; longest tick measured "
        f"{tick_gap_ms:.1f} ms)"
    )
    assert status["accepted"] >= 10 and status["accepted_caps"] >= 1, status
    assert status["caps_refusals"] == {} and set(status["refusals"]) <= {"replayed"}, status
    assert TTL_MS < own_ms <= TTL_MS + tick_gap_ms
    # the shim's part of it: its own figure, then that tick's hover sent at most a tick later;
    # the two trips are the loopback transport's on a shared box, printed, not bounded here
    assert own_ms - 1.0 <= shim_part_ms <= own_ms + tick_gap_ms, (shim_part_ms, own_ms)
