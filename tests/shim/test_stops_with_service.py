"""Operator stops through the real supervisor (`fleetsafe run`) and a real shim: the
supervisor binds the stop, a restarted supervisor reads the latch back from the shim, and the
shim holds throughout, supervisor killed or not."""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import zenoh

from supervisor.shim.keys import write_key_file
from supervisor.stops import envelope as env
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
from tests.shim.stop_kit import operator_key, release_payload, stop_payload
from tests.shim.test_shim_with_service import planner


def _supervisor(fleet: Path, hub_port: int, log: Path) -> subprocess.Popen[str]:
    args = ["-m", "supervisor.cli", "run", "--config", str(fleet),
            "--listen", f"tcp/127.0.0.1:{free_port()}",
            "--connect", f"tcp/127.0.0.1:{hub_port}", "--log-level", "WARNING"]  # fmt: skip
    return spawn(args, log)


def test_the_supervisor_binds_the_stop_and_reads_it_back_after_a_restart(tmp_path: Path) -> None:
    hub_port = free_port()
    key_file = tmp_path / "d1.key"
    write_key_file(key_file, os.urandom(32))
    op_path, op_key = operator_key(tmp_path, "alice")
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(
        'supervisor_id = "sup-test"\n'
        f'[[drones]]\nid = "d1"\nkey_file = "{key_file}"\n'
        f'[stops]\noperators = [{{ id = "alice", key_file = "{op_path}" }}]\n'
    )
    rec = Recorder()
    halt = threading.Event()
    with zenoh.open(hub_config(hub_port)) as hub:
        subs = [hub.declare_subscriber(k, rec) for k in (
            "fleetsafe/sim/d1/setpoint", "fleetsafe/drone/d1/cmd_vel_limited",
            "fleetsafe/drone/d1/caps")]  # fmt: skip
        shim = spawn(shim_args("d1", key_file, hub_port, "--operator-key", f"alice={op_path}"),
                     tmp_path / "shim.log")  # fmt: skip
        sup = _supervisor(fleet, hub_port, tmp_path / "sup.log")
        thread = threading.Thread(target=planner, args=(hub, halt), daemon=True)
        thread.start()

        def limited_since(t0: int) -> list[dict[str, object]]:
            return [m for t, m in rec.get("fleetsafe/drone/d1/cmd_vel_limited") if t >= t0]

        def setpoints_since(t0: int) -> list[dict[str, object]]:
            return [m for t, m in rec.get("fleetsafe/sim/d1/setpoint") if t >= t0]

        def logs() -> str:
            return "\n".join(p.read_text()[-1500:] for p in tmp_path.glob("*.log"))

        try:
            assert wait_for(lambda: any(not s["hover"] for s in setpoints_since(0)), 30.0), logs()
            # the supervisor's own read-back hold (a stop too, by the supervisor) must have
            # ended at the shim's answer before the operator's stop, or the first stop-bound
            # command may still be that hold (seen in CI under load)
            assert wait_for(lambda: any(m["binding"] != "stop" for m in limited_since(0)), 30.0), (
                logs()
            )
            t0 = time.monotonic_ns()
            hub.put(env.STOP_KEY, stop_payload(op_key, "desk-stop"))
            assert wait_for(lambda: any(m["binding"] == "stop" for m in limited_since(t0)), 5.0)
            stopped = next(m for m in limited_since(t0) if m["binding"] == "stop")
            assert stopped["reason"] == "stop desk-stop (hold fleet, by alice): hold"
            assert stopped["velocity_mps"] == [0.0, 0.0, 0.0]
            assert wait_for(
                lambda: any(m.get("stop") for t, m in rec.get("fleetsafe/drone/d1/caps")
                            if t >= t0), 5.0)  # fmt: skip
            reap(sup)  # kill -9
            t1 = time.monotonic_ns()
            time.sleep(0.5)
            assert all(s["hover"] for s in setpoints_since(t1))
            sup = _supervisor(fleet, hub_port, tmp_path / "sup2.log")  # a fresh supervisor
            t2 = time.monotonic_ns()
            desk = "stop desk-stop (hold fleet, by alice): hold"
            assert wait_for(lambda: any(m["reason"] == desk for m in limited_since(t2)), 30.0), (
                logs()
            )  # read back from the shim
            # never an unstopped command while the shim holds the stop: until the shim's answer
            # the new supervisor holds d1 itself, then the stop read back binds it
            assert wait_for(lambda: len(limited_since(t2)) > 20, 30.0), logs()
            after = limited_since(t2)
            assert all(m["binding"] == "stop" for m in after), after
            reasons = [m["reason"] for m in after]
            gate = "stop readback-shim-d1 (hold drone d1, by supervisor-sup-test): hold"
            assert set(reasons) <= {gate, desk}, set(reasons)
            assert set(reasons[reasons.index(desk) :]) == {desk}  # the gate does not come back
            assert all(s["hover"] for s in setpoints_since(t1))
            t3 = time.monotonic_ns()
            hub.put(env.RELEASE_KEY, release_payload(op_key))
            assert wait_for(lambda: any(m["binding"] != "stop" for m in limited_since(t3)), 5.0)
            assert wait_for(lambda: any(not s["hover"] for s in setpoints_since(t3)), 5.0)
        finally:
            halt.set()
            thread.join(2)
            reap(sup)
            status = json.loads(stop(shim).strip().splitlines()[-1])
        for s in subs:
            s.undeclare()
    obeyed = status["stop_obeyed"]["desk-stop"]
    print(
        f"shim: stop obeyed {obeyed['after_ms']:.2f} ms after arrival, tick {obeyed['ticks']:.0f}"
    )
    assert obeyed["ticks"] <= 1 and status["stops"]["active"] == []
