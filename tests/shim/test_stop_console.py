"""`fleetsafe stop / release / stops` and `fleetsafe estop` as real processes against real
shims on loopback (the rig of test_shim_stops.py). Figures are printed (-s)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from tests.shim.shim_testkit import REPO, free_port, spawn, wait_for
from tests.shim.test_shim_stops import Rig, commanding, holding, moving_after


def fleetsafe(rig: Rig, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "supervisor.cli", *args, "--connect", f"tcp/127.0.0.1:{rig.port}"]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=60)


def test_stop_stops_and_release_from_the_console(tmp_path: Path) -> None:
    with Rig(tmp_path, ["d1", "d2"]) as rig:
        alice = f"alice={rig.op_path}"
        t0 = time.monotonic_ns()
        done = fleetsafe(rig, "stop", "--fleet", "--reason", "drill", "--operator-key", alice,
                         "--stop-id", "drill-1")  # fmt: skip
        assert done.returncode == 0, done.stdout + done.stderr
        print(done.stdout)
        assert "held by 2 of 2 holders: shim-d1, shim-d2" in done.stdout
        for d in rig.drones:
            assert wait_for(lambda d=d: holding(rig.rec, d, t0), 5.0)
        listed = fleetsafe(rig, "stops", "--operator-key", alice)
        assert listed.returncode == 0, listed.stderr
        assert "1 active, from 2 holders" in listed.stdout
        assert "drill-1: hold fleet, by alice" in listed.stdout
        # the interlock's key may stop but not release: refused, and the console says so
        refused = fleetsafe(rig, "release", "--fleet", "--reason", "x",
                            "--operator-key", f"panel={rig.panel_path}")  # fmt: skip
        assert refused.returncode == 1 and "still held by shim-d1, shim-d2" in refused.stderr
        t1 = time.monotonic_ns()
        time.sleep(0.3)
        assert all(moving_after(rig.rec, d, t1) == 0 for d in rig.drones)
        released = fleetsafe(rig, "release", "--fleet", "--reason", "clear",
                             "--operator-key", alice)  # fmt: skip
        assert released.returncode == 0, released.stdout + released.stderr
        t2 = time.monotonic_ns()
        for d in rig.drones:
            assert wait_for(lambda d=d: commanding(rig.rec, d, t2), 5.0)


def _estop(rig: Rig, tmp_path: Path, *extra: str) -> subprocess.Popen[str]:
    args = ["-m", "supervisor.cli", "estop", "--id", "panel", "--key-file", str(rig.panel_path),
            "--fleet", "--connect", f"tcp/127.0.0.1:{rig.port}", *extra]  # fmt: skip
    return spawn(args, tmp_path / "estop.log")


def test_estop_file_input_trips_and_its_silence_stops_the_fleet(tmp_path: Path) -> None:
    line = tmp_path / "gpio17-value"
    line.write_text("0\n")
    with Rig(tmp_path, ["d1"]) as rig:
        estop = _estop(rig, tmp_path, "--input", f"file:{line}", "--timeout-ms", "300",
                       "--heartbeat-ms", "50")  # fmt: skip
        try:
            time.sleep(1.0)  # heartbeats flow: the drone flies
            assert commanding(rig.rec, "d1", time.monotonic_ns() - 100_000_000), rig.logs()
            t0 = time.monotonic_ns()
            line.write_text("1\n")  # the door opens
            assert wait_for(lambda: holding(rig.rec, "d1", t0), 5.0), rig.logs()
            print(f"file input tripped -> d1 held {(time.monotonic_ns() - t0) / 1e6:.0f} ms "
                  "later (seen here, polling included)")  # fmt: skip
            line.write_text("0\n")  # closed again: still stopped (latched)
            t1 = time.monotonic_ns()
            time.sleep(0.4)
            assert moving_after(rig.rec, "d1", t1) == 0
            rig.put("fleetsafe/stops/release", _alice_release(rig))
            t2 = time.monotonic_ns()
            assert wait_for(lambda: commanding(rig.rec, "d1", t2), 5.0), rig.logs()
            estop.send_signal(signal.SIGKILL)  # the interlock dies: silence
            estop.wait(5.0)
            t3 = time.monotonic_ns()
            assert wait_for(lambda: holding(rig.rec, "d1", t3), 5.0), rig.logs()
        finally:
            if estop.poll() is None:
                estop.kill()
            estop.communicate(timeout=5.0)
        st = rig.final_status("d1")
    silent = [v for k, v in st["interlock_stops"].items() if k.startswith("panel@")]
    assert silent, st
    last = silent[-1]
    print(f"interlock killed: its stop latched at {last['silent_ms']:.1f} ms of silence "
          f"(timeout 300 ms; the tick before at {last['silent_prev_tick_ms']:.1f} ms)")  # fmt: skip
    assert silent[-1]["silent_prev_tick_ms"] <= 300.0 < silent[-1]["silent_ms"]


def _alice_release(rig: Rig) -> bytes:
    from tests.shim.stop_kit import release_payload

    return release_payload(rig.op_key)


def test_estop_tcp_contact_cut_is_a_stop(tmp_path: Path) -> None:
    port = free_port()
    with Rig(tmp_path, ["d1"]) as rig:
        estop = _estop(rig, tmp_path, "--input", f"tcp:127.0.0.1:{port}", "--timeout-ms", "400")
        try:
            contact = None
            deadline = time.monotonic() + 10.0
            while contact is None and time.monotonic() < deadline:
                try:
                    contact = socket.create_connection(("127.0.0.1", port), timeout=1.0)
                except OSError:
                    time.sleep(0.1)
            assert contact is not None, (tmp_path / "estop.log").read_text()
            for _ in range(10):
                contact.sendall(b"0\n")
                time.sleep(0.05)
            # the adapter started tripped (no contact yet): it sent a stop; release it
            rig.put("fleetsafe/stops/release", _alice_release(rig))
            for _ in range(10):
                contact.sendall(b"0\n")
                time.sleep(0.05)
            t0 = time.monotonic_ns()
            assert wait_for(lambda: commanding(rig.rec, "d1", t0), 5.0), rig.logs()
            t1 = time.monotonic_ns()
            contact.close()  # the wire is cut
            assert wait_for(lambda: holding(rig.rec, "d1", t1), 5.0), rig.logs()
            print(f"tcp contact cut -> d1 held {(time.monotonic_ns() - t1) / 1e6:.0f} ms later")
        finally:
            estop.kill()
            estop.communicate(timeout=5.0)
        st = rig.final_status("d1")
    reasons = [s["reason"] for s in st["stops"]["active"]]
    assert any("input tcp:" in r for r in reasons), reasons
    assert json.dumps(st)


def test_stops_names_a_supervisors_start_up_hold(tmp_path: Path) -> None:
    """A supervisor that has not yet read back a sealed drone's shim holds that drone (its
    limited commands bind `stop`), though no holder lists a signed stop: `fleetsafe stops`
    says which supervisor holds which shims' drones, and for how long at most."""
    import os

    from supervisor.service.config import parse_config
    from supervisor.service.process import SupervisorProcess
    from supervisor.shim.keys import write_key_file

    write_key_file(tmp_path / "d1.key", os.urandom(32))
    write_key_file(tmp_path / "alice.key", os.urandom(32))
    port = free_port()
    config = parse_config({
        "supervisor_id": "s-hold",
        "drones": [{"id": "d1", "key_file": str(tmp_path / "d1.key")}, {"id": "d2"}],
        "stops": {"operators": [{"id": "alice", "key_file": str(tmp_path / "alice.key")}]},
        "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
    })  # fmt: skip
    with SupervisorProcess(config) as sp:
        sp.open_client().close()  # listening and ready; no shim answers for d1
        listed = subprocess.run(
            [sys.executable, "-m", "supervisor.cli", "stops", "--connect",
             f"tcp/127.0.0.1:{port}"],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        status = sp.status()
        assert sp.stop() == 0, sp.log()
    assert listed.returncode == 0, listed.stdout + listed.stderr
    print(listed.stdout)
    assert "0 active, from 1 holders" in listed.stdout  # no signed stop anywhere
    assert (
        "s-hold holds the drones of shim-d1 until it has read back their latched stops "
        "(at start-up, for at most" in listed.stdout
    )
    # the status it read: only the sealed drone's shim (d2 has none), with the time left of
    # the read-back; or, on a box slow enough to pass the 10 s, nothing held any more
    stops = status["stops"]
    if stops["unread_shims"]:
        assert stops["unread_shims"] == ["shim-d1"] and 0.0 <= stops["readback_left_s"] <= 10.0
    else:
        assert stops["readback_left_s"] is None
