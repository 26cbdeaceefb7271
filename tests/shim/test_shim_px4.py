"""The PX4 adapter: frame conversion, and MAVLink that a pymavlink peer on UDP loopback decodes."""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink's first import, as the adapter does
mavutil = pytest.importorskip("pymavlink.mavutil")

from supervisor.shim.keys import write_key_file  # noqa: E402
from supervisor.shim.px4 import TYPE_MASK_VELOCITY_YAW_RATE, Px4Adapter, world_to_ned  # noqa: E402
from tests.shim.shim_testkit import (  # noqa: E402
    free_port,
    hub_config,
    reap,
    shim_args,
    spawn,
    stop,
    supervisor_args,
)

SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"


@pytest.mark.parametrize(
    ("world", "yaw_deg", "ned"),
    [
        ((1.0, 0.0, 0.0), 0.0, (0.0, 1.0, 0.0)),  # world x is east
        ((0.0, 1.0, 0.0), 0.0, (1.0, 0.0, 0.0)),  # world y is north
        ((0.0, 0.0, 1.0), 0.0, (0.0, 0.0, -1.0)),  # up is minus down
        ((1.0, 0.0, 0.0), 90.0, (1.0, 0.0, 0.0)),  # world x turned to point north
        ((0.0, 1.0, 0.0), 90.0, (0.0, -1.0, 0.0)),  # ...then world y points west
    ],
)
def test_world_to_ned(
    world: tuple[float, float, float], yaw_deg: float, ned: tuple[float, ...]
) -> None:
    v, yaw_rate = world_to_ned(world, 0.5, math.radians(yaw_deg))
    assert v == pytest.approx(ned, abs=1e-12)
    assert yaw_rate == -0.5  # counter-clockwise about up is clockwise about down
    assert world_to_ned((0.0, 0.0, 0.0), 0.0)[0] == (0.0, 0.0, 0.0)


def test_type_mask_is_velocity_and_yaw_rate_only() -> None:
    m = mavutil.mavlink
    ignored = (
        m.POSITION_TARGET_TYPEMASK_X_IGNORE
        | m.POSITION_TARGET_TYPEMASK_Y_IGNORE
        | m.POSITION_TARGET_TYPEMASK_Z_IGNORE
        | m.POSITION_TARGET_TYPEMASK_AX_IGNORE
        | m.POSITION_TARGET_TYPEMASK_AY_IGNORE
        | m.POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | m.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    )
    assert ignored == TYPE_MASK_VELOCITY_YAW_RATE


def receive(peer: Any, seconds: float) -> list[tuple[float, Any]]:
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = peer.recv_match(blocking=True, timeout=0.02)
        if msg is not None and msg.get_type() != "BAD_DATA":
            out.append((time.monotonic(), msg))
    return out


def test_adapter_in_process_sends_decodable_setpoints_and_heartbeat() -> None:
    port = free_port(2)  # SOCK_DGRAM
    peer = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    adapter = Px4Adapter(f"udpout:127.0.0.1:{port}", target_system=7, world_yaw_rad=0.0)
    try:
        adapter.send_velocity((1.0, 2.0, 0.5), 0.3, 1_000_000_000)
        adapter.hover(1_050_000_000)
        adapter.hover(2_100_000_000)  # more than a second later: a second heartbeat
        msgs = [m for _, m in receive(peer, 0.3)]
    finally:
        adapter.close()
        peer.close()
    kinds = [m.get_type() for m in msgs]
    assert kinds == ["HEARTBEAT", SETPOINT, SETPOINT, "HEARTBEAT", SETPOINT]
    sp = msgs[1]
    assert sp.get_msgbuf()[0] == 0xFD, "MAVLink 2 framing"
    assert (sp.target_system, sp.target_component) == (7, 1)
    assert sp.coordinate_frame == mavutil.mavlink.MAV_FRAME_LOCAL_NED
    assert sp.type_mask == TYPE_MASK_VELOCITY_YAW_RATE
    assert (sp.vx, sp.vy, sp.vz) == pytest.approx((2.0, 1.0, -0.5))
    assert sp.yaw_rate == pytest.approx(-0.3)
    assert (msgs[2].vx, msgs[2].vy, msgs[2].vz, msgs[2].yaw_rate) == (0.0, 0.0, 0.0, 0.0)
    assert msgs[2].time_boot_ms - sp.time_boot_ms == 50
    hb = msgs[0]
    assert hb.type == mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert hb.get_srcComponent() == mavutil.mavlink.MAV_COMP_ID_ONBOARD_COMPUTER


def test_shim_process_streams_setpoints_at_the_tick_rate_and_hovers(tmp_path: Path) -> None:
    """The shim process, fed by the fake supervisor, streams to a pymavlink peer on loopback."""
    zport, mport = free_port(), free_port(2)
    key_file = tmp_path / "d1.key"
    write_key_file(key_file, os.urandom(32))
    peer = mavutil.mavlink_connection(f"udpin:127.0.0.1:{mport}")
    tick_hz = 20.0
    with zenoh.open(hub_config(zport)):
        px4 = ["--autopilot", "px4", "--mavlink", f"udpout:127.0.0.1:{mport}"]
        shim = spawn(shim_args("d1", key_file, zport, *px4), tmp_path / "shim.log")
        velocity = ["--velocity", "1.0", "0.5", "0.25"]
        sup = spawn(supervisor_args(zport, {"d1": key_file}, *velocity), tmp_path / "sup.log")
        try:

            def moving(m: Any) -> bool:
                return m.get_type() == SETPOINT and m.vx != 0.0

            start = time.monotonic()
            while time.monotonic() - start < 15.0:
                msg = peer.recv_match(type=SETPOINT, blocking=True, timeout=0.1)
                if msg is not None and moving(msg):
                    break
            window = receive(peer, 1.5)
            reap(sup)
            t_kill = time.monotonic()
            after = receive(peer, 0.6)
        finally:
            reap(sup)
            out = stop(shim)
            peer.close()
    setpoints = [(t, m) for t, m in window if m.get_type() == SETPOINT]
    span_s = setpoints[-1][0] - setpoints[0][0]
    rate_hz = (len(setpoints) - 1) / span_s
    heartbeats = [m for _, m in window if m.get_type() == "HEARTBEAT"]
    hover_t = next(t for t, m in after if m.get_type() == SETPOINT and m.vx == 0.0)
    print(
        f"\nMAVLink setpoints: {len(setpoints)} in {span_s:.2f} s = {rate_hz:.1f} Hz "
        f"(configured {tick_hz:.0f} Hz); heartbeats {len(heartbeats)}; "
        f"zero-velocity setpoint {1e3 * (hover_t - t_kill):.0f} ms after kill -9"
        f" (longest tick {1e3 * max(b[0] - a[0] for a, b in itertools.pairwise(setpoints)):.0f} ms)"
    )
    assert 0.75 * tick_hz <= rate_hz <= 1.25 * tick_hz
    assert 1 <= len(heartbeats) <= 3
    for _, m in setpoints:
        assert m.coordinate_frame == mavutil.mavlink.MAV_FRAME_LOCAL_NED
        assert m.type_mask == TYPE_MASK_VELOCITY_YAW_RATE
        assert (m.vx, m.vy, m.vz, m.yaw_rate) == pytest.approx((0.5, 1.0, -0.25, -0.2))
    # the control: the longest interval between two setpoints while served, in this run; the
    # last command arrived before the kill, so the TTL ran out at most 0.25 s after it, the zero
    # went out on the next tick and reached this process within about one more such interval
    tick_gap_s = max(1 / tick_hz, max(b[0] - a[0] for a, b in itertools.pairwise(setpoints)))
    assert hover_t - t_kill <= 0.25 + 2 * tick_gap_s, tick_gap_s
    last = [m for _, m in after if m.get_type() == SETPOINT][-3:]
    assert all((m.vx, m.vy, m.vz, m.yaw_rate) == (0.0, 0.0, 0.0, 0.0) for m in last)
    assert json.loads(out)["mode"] == "hover"
