"""The shim's px4-zenoh adapter in its own process, against the PX4 stand-in (px4_standin.py),
on real zenoh sessions over loopback.

Topology: this process hosts the vehicle's router (router mode, as the companion computer's
`zenohd`/`rmw_zenohd`) and observes PX4's keys on it; the stand-in is a client of it, as PX4's
zenoh-pico is, and so is the shim's vehicle session. The fleet side is a peer listening here
(or a router in its own process, when the test kills it); the fake supervisor and the shim's
fleet session connect to it. Figures are printed (`pytest -s`); bounds are the configured TTL,
tick, fleet-loss and COM_OF_LOSS_T plus the largest gap between two setpoints measured in the
same run, never a wall-clock constant.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import statistics
import time
from pathlib import Path

import pytest

from supervisor.shim.keys import write_key_file
from supervisor.zenoh_session import open_session
from tests.shim.px4_zenoh_kit import (
    ROUTER,
    Proc,
    RawRecorder,
    client_config,
    free_ports,
    max_gap_s,
    px4_zenoh_args,
    router_config,
    setpoint_velocity,
    standin_args,
)
from tests.shim.shim_testkit import (
    hub_config,
    reap,
    shim_args,
    spawn,
    supervisor_args,
    wait_for,
)

TTL_S = 0.25
TICK_HZ = 20.0
TICK_S = 1.0 / TICK_HZ
OFFBOARD_LOSS_S = 1.0  # COM_OF_LOSS_T's default (v1.16 commander_params.c; the note's §2.8)
STANDIN_POLL_S = 0.02  # the stand-in checks the heartbeat at its odometry rate, 50 Hz
SP, HB, ODO = (
    "fmu/in/trajectory_setpoint",
    "fmu/in/offboard_control_mode",
    "fmu/out/vehicle_odometry",
)
# world (x east, y north, z up) velocity commanded, and what PX4 must receive (NED)
WORLD = (0.5, 1.0, 0.25)  # north-east and up
NED = (1.0, 0.5, -0.25)
HOVER = (0.0, 0.0, 0.0)


def make_key(tmp_path: Path, drone_id: str) -> Path:
    path = tmp_path / f"{drone_id}.key"
    write_key_file(path, os.urandom(32))
    return path


def shim(drone_id: str, key: Path, fleet_port: int, vehicle_port: int, log: Path,
         *extra: str) -> Proc:  # fmt: skip
    timing = ("--ttl-ms", str(TTL_S * 1e3), "--tick-hz", str(TICK_HZ), "--px4-discovery-s", "0.5")
    args = shim_args(drone_id, key, fleet_port, *px4_zenoh_args(vehicle_port, *timing, *extra))
    return Proc(args, log)


def moving(rec: RawRecorder, ned: tuple[float, float, float], domain: int = 0) -> bool:
    return any(setpoint_velocity(p)[0] == ned for _, _, k, p in rec.get(f"{domain}/{SP}"))


def velocities(rec: RawRecorder, contains: str, after_ns: int = 0) -> set[tuple[float, ...]]:
    return {setpoint_velocity(p)[0] for _, _, _, p in rec.get(contains, after_ns)}


def test_streams_ned_with_the_heartbeat_publishes_pose_and_hovers_on_supervisor_kill(
    tmp_path: Path,
) -> None:
    fport, vport = free_ports(2)
    key = make_key(tmp_path, "d1")
    rec, fleet = RawRecorder(), RawRecorder()
    with open_session(hub_config(fport)) as hub, open_session(router_config(vport)) as router:
        router.declare_subscriber("0/fmu/**", rec)
        hub.declare_subscriber("fleetsafe/drone/d1/*", fleet)
        standin = Proc(standin_args(vport), tmp_path / "standin.log")
        standin.wait("ready", 20.0)
        node = shim("d1", key, fport, vport, tmp_path / "shim.log")
        velocity = ["--velocity", *map(str, WORLD), "--yaw-rate", "0.2"]
        sup = spawn(supervisor_args(fport, {"d1": key}, *velocity), tmp_path / "sup.log")
        try:
            standin.wait("offboard", 30.0)
            assert wait_for(lambda: moving(rec, NED), 10.0)
            assert wait_for(lambda: NED in [tuple(e["velocity_ned"])
                                            for e in standin.events("setpoint")], 10.0)  # fmt: skip
            t0 = time.monotonic_ns()
            time.sleep(1.5)
            t1 = time.monotonic_ns()
            reap(sup)
            t_kill = time.monotonic_ns()
            time.sleep(TTL_S + 1.5 * OFFBOARD_LOSS_S)  # hovering well past COM_OF_LOSS_T
            t_end = time.monotonic_ns()
        finally:
            reap(sup)
            node.terminate()
            standin.terminate()
    # served: every tick a velocity setpoint, each followed by its heartbeat, in NED
    window = [s for s in rec.get(SP, t0) if s[0] < t1]
    heartbeats = [s for s in rec.get(HB, t0) if s[0] < t1]
    decoded = [setpoint_velocity(p) for *_, p in window]
    # each exactly the command in NED, or exactly a hover (the TTL ran out: a fake supervisor
    # starved of CPU for a TTL is a supervisor gone, and the shim does what it must)
    commanded = [(v, yaw, nan) for v, yaw, nan in decoded if v != HOVER or yaw != 0.0]
    assert all(v == NED and abs(yaw + 0.2) < 1e-6 and nan for v, yaw, nan in commanded), decoded
    assert len(commanded) >= len(decoded) // 2, f"{len(decoded) - len(commanded)} hovers"
    span_s = (window[-1][0] - window[0][0]) / 1e9
    rate_hz = (len(window) - 1) / span_s
    hb_hz = (len(heartbeats) - 1) / ((heartbeats[-1][0] - heartbeats[0][0]) / 1e9)
    gap_s = max(TICK_S, max_gap_s([s[0] for s in window]))
    assert abs(len(window) - len(heartbeats)) <= 1
    assert hb_hz >= 2.0, "PX4 needs the offboard heartbeat at 2 Hz or more"
    # the supervisor killed: the TTL runs out, hover setpoints go on with the heartbeat
    last_cmd = fleet.times("cmd_vel_limited")[-1]
    after = rec.get(SP, t_kill)
    hover_t = next(t for t, _, _, p in after if setpoint_velocity(p)[0] == HOVER)
    assert velocities(rec, SP, hover_t) == {HOVER}
    hb_after = rec.times(HB, hover_t)
    hover_gap_s = max_gap_s([hover_t, *hb_after, t_end])
    assert hover_gap_s < OFFBOARD_LOSS_S  # the heartbeat went on: PX4 stays in offboard
    events = standin.events()
    failsafes = [e for e in events if e["event"] == "failsafe"]
    early = [e for e in failsafes if e["t_ns"] <= t_end]
    hb_gap_all = max_gap_s(rec.times(HB, t0))
    assert not early, (
        f"offboard lost while served: {early} (t0 {t0}, kill {t_kill}, end {t_end}); "
        f"largest heartbeat gap at the router {hb_gap_all:.3f} s"
    )
    assert not [e for e in events if e["event"] == "stale_setpoint_held"]
    assert {tuple(e["velocity_ned"]) for e in standin.events("setpoint")} <= {NED, HOVER}
    # the fleet pose from the stand-in's odometry: world frame, epoch ns
    window_poses = [(t, w, json.loads(p)) for t, w, _, p in fleet.get("pose") if t0 <= t < t1]
    lags_ms = [(w - pose["stamp_ns"]) / 1e6 for _, w, pose in window_poses]
    # stamped in epoch ns (µs since boot read as epoch would be 56 years off), never ahead
    assert all(0.0 <= lag < 60_000.0 for lag in lags_ms), lags_ms
    # from the first odometry flown at the commanded velocity on (the stand-in may receive the
    # setpoint a little after this process's subscriber did), every pose shows it
    first = next(k for k, (*_, pose) in enumerate(window_poses) if any(pose["velocity_mps"]))
    poses = window_poses[first:]
    assert len(poses) >= len(window_poses) // 2
    for _, _, pose in poses:
        assert pose["velocity_mps"] == pytest.approx(WORLD, abs=1e-6)
        assert pose["orientation_wxyz"] == pytest.approx([0.5**0.5, 0.0, 0.0, 0.5**0.5])
    a, b = poses[0][2], poses[-1][2]
    dt_s = (b["stamp_ns"] - a["stamp_ns"]) / 1e9
    moved = [(pb - pa) / dt_s for pa, pb in zip(a["position_m"], b["position_m"], strict=True)]
    assert moved == pytest.approx(WORLD, rel=0.1)
    status = node.status()
    to_shim_ns = status["ttl_hover_from_ns"] - last_cmd
    hover_wall_ns = next(w for t, w, _, _ in after if t == hover_t)
    to_router_ns = hover_wall_ns - rec.source_wall_ns(hover_t)
    kill_to_hover_ms = (hover_t - t_kill) / 1e6
    lag_ms = statistics.median(lags_ms)
    print(
        f"\npx4-zenoh: setpoints {rate_hz:.1f} Hz, heartbeat {hb_hz:.1f} Hz (tick {TICK_HZ:.0f} "
        f"Hz, largest setpoint gap {gap_s * 1e3:.0f} ms); pose stamp {lag_ms:.1f} ms before "
        f"arrival (median); last limited command -> hover setpoint at the vehicle "
        f"{(hover_t - last_cmd) / 1e6:.0f} ms (the command's trip to the shim "
        f"{to_shim_ns / 1e6:.1f} ms, the hover's to the router {to_router_ns / 1e6:.1f} ms), "
        f"supervisor kill -9 -> hover "
        f"{kill_to_hover_ms:.0f} ms (TTL {TTL_S * 1e3:.0f} ms); shim's own TTL figure "
        f"{status['ttl_hover_after_ms']:.0f} ms; largest heartbeat gap while hovering "
        f"{hover_gap_s * 1e3:.0f} ms"
    )
    # on the shim's clock: after the TTL, at the next tick, late by at most what the largest
    # gap between two setpoints (a tick plus its lateness) measured in the run shows
    shim_ttl_s = status["ttl_hover_after_ms"] / 1e3
    assert TTL_S < shim_ttl_s <= TTL_S + gap_s
    # across processes, split where the shim is: the last command's trip from the hub to the
    # shim, the shim's part, and the hover setpoint's trip from its put to the router
    # (CLOCK_MONOTONIC and the wall clock are each one clock for every process on this host).
    # The shim's part is bounded: its TTL figure, then that tick's hover put at most a gap
    # later (not held back in the shim). The trips are the loopback transport's on a shared
    # box, printed: a stall of another process there is not the shim's (18 Dec: 540 ms end to
    # end with the shim's part in bound).
    shim_part_ns = (hover_t - last_cmd) - to_shim_ns - to_router_ns
    assert shim_ttl_s * 1e9 - 1e6 <= shim_part_ns <= (shim_ttl_s + gap_s) * 1e9, (
        f"shim's part {shim_part_ns / 1e6:.1f} ms, TTL figure {shim_ttl_s * 1e3:.1f} ms, "
        f"largest setpoint gap {gap_s * 1e3:.0f} ms"
    )
    autopilot = status["autopilot"]
    assert autopilot["type_hash_sources"] == dict.fromkeys(autopilot["type_hash_sources"],
                                                            "discovered")  # fmt: skip
    assert autopilot["odometry_refused"] == {} and autopilot["poses_published"] > 0


def test_fleet_link_loss_stops_the_heartbeat_and_px4s_offboard_loss_takes_over(
    tmp_path: Path,
) -> None:
    fport, vport = free_ports(2)
    key = make_key(tmp_path, "d1")
    fleet_loss_s = 0.3
    rec, cmds = RawRecorder(), RawRecorder()
    fleet_router = Proc([str(ROUTER), str(fport)], tmp_path / "router.log")
    fleet_router.wait("ready", 20.0)
    with open_session(router_config(vport)) as router, open_session(client_config(fport)) as obs:
        router.declare_subscriber("0/fmu/**", rec)
        obs.declare_subscriber("fleetsafe/drone/d1/cmd_vel_limited", cmds)
        standin = Proc(standin_args(vport), tmp_path / "standin.log")
        standin.wait("ready", 20.0)
        loss = ("--zenoh-mode", "client", "--fleet-loss-ms", str(fleet_loss_s * 1e3))
        node = shim("d1", key, fport, vport, tmp_path / "shim.log", *loss)
        sup = spawn(supervisor_args(fport, {"d1": key}, "--velocity", *map(str, WORLD)),
                    tmp_path / "sup.log")  # fmt: skip
        try:
            standin.wait("offboard", 30.0)
            assert wait_for(lambda: moving(rec, NED), 10.0)
            t0 = time.monotonic_ns()
            time.sleep(1.0)
            fleet_router.proc.kill()  # the fleet's router dies: the shim is cut off
            t_kill = time.monotonic_ns()
            failsafe = standin.wait("failsafe", 10.0)
            time.sleep(0.5)
        finally:
            reap(sup)
            node.terminate()
            standin.terminate()
            fleet_router.terminate()
    gap_s = max(TICK_S, max_gap_s(rec.times(SP, t0)[:20]))
    last_cmd = cmds.times("cmd_vel_limited")[-1]
    last_hb = rec.times(HB)[-1]
    last_sp = rec.times(SP)[-1]
    print(
        f"\npx4-zenoh fleet link lost: last limited command -> stand-in failsafe "
        f"{(failsafe['t_ns'] - last_cmd) / 1e6:.0f} ms; router kill -> last heartbeat "
        f"{(last_hb - t_kill) / 1e6:.0f} ms (fleet_loss {fleet_loss_s * 1e3:.0f} ms); last "
        f"heartbeat -> failsafe {(failsafe['t_ns'] - failsafe['last_heartbeat_ns']) / 1e6:.0f} ms"
        f" (COM_OF_LOSS_T {OFFBOARD_LOSS_S * 1e3:.0f} ms); largest setpoint gap "
        f"{gap_s * 1e3:.0f} ms"
    )
    # the heartbeat stopped within fleet_loss_ms and a tick of the loss, and nothing after it
    assert last_hb - t_kill <= (fleet_loss_s + TICK_S + gap_s) * 1e9
    assert last_sp - last_hb <= gap_s * 1e9
    # so the stand-in's offboard-loss rule fired COM_OF_LOSS_T after the last heartbeat
    since_hb_s = (failsafe["t_ns"] - failsafe["last_heartbeat_ns"]) / 1e9
    assert OFFBOARD_LOSS_S < since_hb_s <= OFFBOARD_LOSS_S + STANDIN_POLL_S + gap_s
    assert not standin.events("stale_setpoint_held")
    assert node.status()["autopilot"]["release_reason"] == "fleet_link_lost"


def test_a_stalled_shim_stops_setpoints_and_heartbeat_together(tmp_path: Path) -> None:
    """SIGSTOP: the tick loop stops (a hung process); the heartbeat cannot outlive it."""
    fport, vport = free_ports(2)
    key = make_key(tmp_path, "d1")
    rec = RawRecorder()
    with open_session(hub_config(fport)), open_session(router_config(vport)) as router:
        router.declare_subscriber("0/fmu/**", rec)
        standin = Proc(standin_args(vport), tmp_path / "standin.log")
        standin.wait("ready", 20.0)
        node = shim("d1", key, fport, vport, tmp_path / "shim.log")
        sup = spawn(supervisor_args(fport, {"d1": key}, "--velocity", *map(str, WORLD)),
                    tmp_path / "sup.log")  # fmt: skip
        try:
            standin.wait("offboard", 30.0)
            assert wait_for(lambda: moving(rec, NED), 10.0)
            t0 = time.monotonic_ns()
            time.sleep(0.5)
            os.kill(node.proc.pid, signal.SIGSTOP)
            t_stop = time.monotonic_ns()
            failsafe = standin.wait("failsafe", 10.0)
        finally:
            if node.proc.poll() is None:
                os.kill(node.proc.pid, signal.SIGCONT)
            reap(sup)
            node.terminate()
            standin.terminate()
    gap_s = max(TICK_S, max_gap_s(rec.times(SP, t0)[:10]))
    last_sp, last_hb = rec.times(SP, t0)[-1], rec.times(HB, t0)[-1]
    last_sp = max(t for t in rec.times(SP, t0) if t <= failsafe["t_ns"])
    last_hb = max(t for t in rec.times(HB, t0) if t <= failsafe["t_ns"])
    print(
        f"\npx4-zenoh stalled shim: SIGSTOP -> stand-in failsafe "
        f"{(failsafe['t_ns'] - t_stop) / 1e6:.0f} ms (COM_OF_LOSS_T {OFFBOARD_LOSS_S * 1e3:.0f} "
        f"ms); last heartbeat {(last_hb - last_sp) / 1e6:.1f} ms after the last setpoint"
    )
    assert abs(last_hb - last_sp) <= gap_s * 1e9
    assert failsafe["velocity_ned"] == pytest.approx(NED)  # it was flying: PX4 takes over
    assert failsafe["t_ns"] - t_stop <= (OFFBOARD_LOSS_S + STANDIN_POLL_S + 2 * gap_s) * 1e9
    assert not standin.events("stale_setpoint_held")


@pytest.mark.parametrize("isolation", ["domain", "router"])
def test_two_vehicles_never_see_each_others_setpoints(tmp_path: Path, isolation: str) -> None:
    """`domain`: one router, the vehicles in ZENOH_DOMAIN_ID 1 and 2. `router`: each vehicle its
    own router, both in domain 0, so with identical keys. Vehicle 2 declares no liveliness
    tokens (ZENOH_RMW_LIVELINESS=n): its shim uses the computed hashes."""
    fport, v1, v2 = free_ports(3)
    vports = {1: v1, 2: v2} if isolation == "router" else {1: v1, 2: v1}
    domains = {1: 1, 2: 2} if isolation == "domain" else {1: 0, 2: 0}
    keys = {n: make_key(tmp_path, f"d{n}") for n in (1, 2)}
    want = {1: (0.0, 1.0, 0.0), 2: (1.0, 0.0, 0.0)}  # NED of: d1 east, d2 north
    world = {1: (1.0, 0.0, 0.0), 2: (0.0, 1.0, 0.0)}
    recs = {n: RawRecorder() for n in (1, 2)}  # everything on vehicle n's router
    procs: list[Proc] = []
    sups = []
    statuses = RawRecorder()  # the shims' status, published every 0.5 s on the fleet
    with contextlib.ExitStack() as stack:
        hub = stack.enter_context(open_session(hub_config(fport)))
        hub.declare_subscriber("fleetsafe/shim/*/status", statuses)
        routers = {p: stack.enter_context(open_session(router_config(p)))
                   for p in set(vports.values())}  # fmt: skip
        for n in (1, 2):
            routers[vports[n]].declare_subscriber("**", recs[n])
        try:
            standins = {}
            for n in (1, 2):
                extra = ["--domain", str(domains[n]), "--guid", f"{n}{n}" * 16]
                extra += ["--no-liveliness"] if n == 2 else []
                standins[n] = Proc(standin_args(vports[n], *extra), tmp_path / f"standin{n}.log")
                procs.append(standins[n])
            for s in standins.values():
                s.wait("ready", 20.0)
            for n in (1, 2):
                procs.append(shim(f"d{n}", keys[n], fport, vports[n], tmp_path / f"shim{n}.log",
                                  "--px4-domain-id", str(domains[n])))  # fmt: skip
                velocity = ["--velocity", *map(str, world[n]), "--supervisor-id", f"s{n}"]
                sups.append(spawn(supervisor_args(fport, {f"d{n}": keys[n]}, *velocity),
                                  tmp_path / f"sup{n}.log"))  # fmt: skip
            for n, s in standins.items():
                s.wait("offboard", 30.0)
                assert wait_for(lambda n=n: moving(recs[n], want[n], domains[n]), 10.0)  # type: ignore[misc]
            time.sleep(1.0)
        finally:
            for p in sups:
                reap(p)
            for proc in reversed(procs):
                proc.terminate()
    hash_chunk = "RIHS01_9a7deb0cb7db5e52b441169a284b90188c4efdf06b302d55cb1db33ca0358c1a"
    for n, s in standins.items():
        on_router = {d for m, d in domains.items() if vports[m] == vports[n]}
        assert {k for *_, k, _ in recs[n].get(SP)} == {
            f"{d}/{SP}/{SP_TYPE}/{hash_chunk}" for d in on_router
        }
        seen = velocities(recs[n], f"{domains[n]}/{SP}")
        received = {tuple(e["velocity_ned"]) for e in s.events("setpoint")}
        print(f"\n{isolation} isolation, vehicle {n}: setpoints on its key {sorted(seen)}, "
              f"received by its stand-in {sorted(received)}")  # fmt: skip
        assert seen == {want[n], HOVER} and received <= {want[n], HOVER}
        assert any(e["velocity_ned"] == list(want[n]) for e in s.events("setpoint"))
    sources = [json.loads(statuses.get(f"shim/d{n}/")[-1][3])["autopilot"]["type_hash_sources"]
               for n in (1, 2)]  # fmt: skip
    assert [a[SP_TYPE] for a in sources] == ["discovered", "computed"]


SP_TYPE = "px4_msgs::msg::dds_::TrajectorySetpoint_"
