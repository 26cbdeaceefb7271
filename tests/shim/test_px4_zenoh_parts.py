"""The px4-zenoh adapter's pure parts: frames, PX4 boot time to epoch, the vehicle's tokens,
and its settings."""

from __future__ import annotations

import argparse
import json
import math
import random
import struct
from types import SimpleNamespace

import pytest

from supervisor.shim import config
from supervisor.shim.boot_clock import BootClock
from supervisor.shim.frames import attitude_to_world, ned_to_world, rotate
from supervisor.shim.px4 import world_to_ned
from supervisor.shim.px4_graph import VehicleGraph, parse_token
from supervisor.shim.px4_pose import OdometryToPose
from supervisor.wire import px4_msgs
from supervisor.wire import rmw_zenoh as rmw

SETPOINT_TOPIC = "/fmu/in/trajectory_setpoint"
TS = px4_msgs.TRAJECTORY_SETPOINT
COMPUTED = px4_msgs.TYPE_HASHES[TS]


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -30.0, 200.0])
def test_ned_to_world_inverts_world_to_ned(yaw_deg: float) -> None:
    rng = random.Random(1)
    for _ in range(50):
        v = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5))
        ned, _ = world_to_ned(v, 0.0, math.radians(yaw_deg))
        assert ned_to_world(ned, math.radians(yaw_deg)) == pytest.approx(v, abs=1e-12)
    # with world x east: north (NED x) is world y, east (NED y) is world x, down is -z
    assert ned_to_world((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)


def _random_unit_quat(rng: random.Random) -> tuple[float, float, float, float]:
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -30.0])
def test_attitude_maps_body_axes_like_the_vectors(yaw_deg: float) -> None:
    """fleetsafe's attitude turns body FLU forward/left/up where PX4's turns FRD forward,
    -right, -down, seen in the world frame."""
    rng = random.Random(2)
    yaw = math.radians(yaw_deg)
    for _ in range(50):
        q = _random_unit_quat(rng)
        qw = attitude_to_world(q, yaw)
        assert math.isclose(sum(c * c for c in qw), 1.0) and qw[0] >= 0.0
        for flu, frd in (((1, 0, 0), (1, 0, 0)), ((0, 1, 0), (0, -1, 0)), ((0, 0, 1), (0, 0, -1))):
            expected = ned_to_world(rotate(q, frd), yaw)
            assert rotate(qw, flu) == pytest.approx(expected, abs=1e-9)


def test_level_nose_north_is_yaw_90_in_enu() -> None:
    h = math.sqrt(0.5)
    assert attitude_to_world((1.0, 0.0, 0.0, 0.0)) == pytest.approx((h, 0.0, 0.0, h))
    # PX4 yaw 90° (nose east) is fleetsafe's identity with world x east
    east = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    assert attitude_to_world(east) == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-12)


def test_boot_clock_takes_the_least_delay_and_never_stamps_after_arrival() -> None:
    clock = BootClock(window_ns=1_000_000_000)
    assert clock.to_epoch_ns(5) is None
    epoch_at_boot = 1_800_000_000_000_000_000
    delays_ns = [3_000_000, 1_000_000, 7_000_000, 2_000_000]
    for k, delay in enumerate(delays_ns):
        px4_us = 10_000_000 + 10_000 * k
        arrival = epoch_at_boot + px4_us * 1000 + delay
        clock.observe(px4_us, arrival, 100_000_000 * k)
        assert clock.to_epoch_ns(px4_us) <= arrival  # type: ignore[operator]
    # the least delay (1 ms) is the offset's error
    assert clock.to_epoch_ns(10_000_000) == epoch_at_boot + 10_000_000_000 + 1_000_000
    # that estimate ages out of the window; the newest ones remain
    clock.observe(10_100_000, epoch_at_boot + 10_100_000_000 + 5_000_000, 1_150_000_000)
    assert clock.to_epoch_ns(10_000_000) == epoch_at_boot + 10_000_000_000 + 2_000_000
    # PX4 rebooted: its clock restarts, the history goes
    clock.observe(1_000, 1_900_000_000_000_000_000, 1_200_000_000)
    assert clock.reboots == 1
    assert clock.to_epoch_ns(1_000) == 1_900_000_000_000_000_000


def token(hash_chunk: str = COMPUTED, node: str = "px4_aabb", zid: str = "z1") -> str:
    topic = "%fmu%in%trajectory_setpoint"
    return f"@ros2_lv/0/{zid}/0/11/MS/%/%/{node}/{topic}/{TS}/{hash_chunk}/::,7:,:,:,,"


def test_tokens_parsed_as_px4_writes_them() -> None:
    e = parse_token(token(), 0)
    assert e is not None
    assert (e.node, e.kind, e.topic, e.dds_type, e.type_hash) == (
        "z1/px4_aabb", "MS", SETPOINT_TOPIC, TS, COMPUTED
    )  # fmt: skip
    assert parse_token(token() + "/backends:cpu:", 0) is not None  # Rolling's extra chunk
    assert parse_token(token(), 1) is None  # another domain
    assert parse_token(token(node="fleetsafe_shim_d1"), 0) is None  # not a vehicle
    assert parse_token("@ros2_lv/0/z1/0/0/NN/%/%/px4_aabb", 0) is None  # a node token


def test_graph_resolves_hashes_and_counts_vehicles() -> None:
    g = VehicleGraph(0)
    r = g.resolve("MS", SETPOINT_TOPIC, TS, COMPUTED)
    assert (r.type_hash, r.source) == (COMPUTED, "computed")  # no tokens: the fallback
    g.on_token(token("TypeHashNotSupported"), True)  # a Humble build
    r = g.resolve("MS", SETPOINT_TOPIC, TS, COMPUTED)
    assert (r.type_hash, r.source) == ("TypeHashNotSupported", "discovered")
    g.on_token(token("TypeHashNotSupported"), False)
    other = "RIHS01_" + "ab" * 32
    g.on_token(token(other), True)
    r = g.resolve("MS", SETPOINT_TOPIC, TS, COMPUTED)
    assert r.type_hash is None and "not the layout this shim encodes" in r.source
    assert VehicleGraph(0, trust_type_hashes=True).resolve("MS", SETPOINT_TOPIC, TS, COMPUTED)
    g.on_token(token(other), False)
    g.on_token(token(), True)
    assert g.vehicles("MS", SETPOINT_TOPIC, TS) == {"z1/px4_aabb"}
    g.on_token(token(node="px4_ccdd", zid="z2"), True)
    assert g.vehicles("MS", SETPOINT_TOPIC, TS) == {"z1/px4_aabb", "z2/px4_ccdd"}
    g.on_token(token(other, node="px4_eeff", zid="z3"), True)
    assert "disagree" in g.resolve("MS", SETPOINT_TOPIC, TS, COMPUTED).source


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    config.add_arguments(parser)
    return parser.parse_args(argv)


def test_px4_zenoh_settings_from_file_and_flags(tmp_path) -> None:  # type: ignore[no-untyped-def]
    shim_toml = tmp_path / "shim.toml"
    shim_toml.write_text(
        '[shim]\ndrone_id = "d7"\nkey_files = ["d7.key"]\nautopilot = "px4-zenoh"\n'
        'px4_domain_id = 7\nfleet_loss_ms = 300\n[shim.zenoh]\nmode = "client"\n'
        "multicast_scouting = false\n"
        'connect = ["tcp/10.0.0.2:7447"]\n[shim.vehicle_zenoh]\nconnect = ["tcp/127.0.0.1:7448"]\n'
    )
    s = config.from_args(parse("--config", str(shim_toml), "--px4-namespace", "drone7"))
    assert (s.autopilot, s.px4_domain_id, s.fleet_loss_ms) == ("px4-zenoh", 7, 300)
    assert s.px4_namespace == "drone7" and s.px4_trust_type_hashes is False
    assert s.vehicle_zenoh.mode == "client" and s.vehicle_zenoh.connect == ["tcp/127.0.0.1:7448"]
    assert not s.vehicle_zenoh.multicast_scouting
    plain = ("--drone-id", "d1", "--insecure-no-auth", "--autopilot", "px4-zenoh")
    with pytest.raises(ValueError, match="turn zenoh's multicast scouting off"):
        config.from_args(parse(*plain))
    defaults = config.from_args(parse(*plain, "--no-multicast-scouting"))
    assert defaults.vehicle_zenoh.connect == ["tcp/127.0.0.1:7447"]
    with pytest.raises(ValueError, match="vehicle's own router"):
        config.from_args(
            parse("--config", str(shim_toml), "--vehicle-connect", "tcp/10.0.0.2:7447")
        )
    bad = tmp_path / "bad.toml"
    bad.write_text('[shim]\ndrone_id = "x"\nautopilot = "px4-zenoh"\n[shim.zenoh]\n'
                   "multicast_scouting = false\n")  # fmt: skip
    config.from_args(parse("--config", str(bad), "--insecure-no-auth"))
    bad.write_text('[shim]\ndrone_id = "x"\nautopilot = "px4-zenoh"\npx4_domain_id = 300\n')
    with pytest.raises(ValueError, match=r"px4_domain_id 300: an integer in 0\.\.232"):
        config.from_args(parse("--config", str(bad), "--insecure-no-auth"))
    bad.write_text('[shim]\ndrone_id = "x"\nautopilot = "px4-zenoh"\npx4_namespace = "a b"\n')
    with pytest.raises(ValueError, match="px4_namespace"):
        config.from_args(parse("--config", str(bad), "--insecure-no-auth"))


def test_the_adapter_loads_nothing_heavy() -> None:
    """On the drone, px4-zenoh needs zenoh, xxhash (rmw_zenoh's GIDs) and fleetsafe's wire
    codecs, nothing else (no numpy, pydantic, mcap ...)."""
    import os
    import subprocess
    import sys

    from tests.shim.shim_testkit import REPO
    from tests.shim.test_shim_packaging import FORBIDDEN

    code = (
        "import json, sys\nimport supervisor.shim.px4_zenoh\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r})))"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=30)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []


ODOMETRY = struct.Struct("<QQB3x3f4fB3x3f3f3f3f3fBb")  # the note's §2.7 layout, by hand


def odometry(t_us: int, velocity_frame: int = 1, position=(1.0, 2.0, -3.0),  # type: ignore[no-untyped-def]
             q=(1.0, 0.0, 0.0, 0.0), velocity=(0.5, -0.25, 0.125)) -> bytes:  # fmt: skip
    body = ODOMETRY.pack(t_us, t_us, 1, *position, *q, velocity_frame, *velocity,
                         *([0.0] * 12), 0, 0)  # fmt: skip
    return b"\x00\x01\x00\x00" + body


def test_odometry_to_pose_frames_time_and_refusals() -> None:
    published: list[str] = []
    conv = OdometryToPose(published.append)
    epoch_at_boot = 1_800_000_000_000_000_000
    t_us = 3_600_000_000
    arrival = epoch_at_boot + t_us * 1000 + 2_000_000  # 2 ms in transit
    attachment = rmw.encode_attachment(1, t_us, bytes(16))  # PX4's: µs since boot
    pose = conv.pose(odometry(t_us), attachment, arrival, 0)
    assert pose["stamp_ns"] == arrival - 2_000_000 + 2_000_000  # the one sample's offset
    assert pose["position_m"] == pytest.approx([2.0, 1.0, 3.0])  # NED (n, e, d) -> (e, n, -d)
    assert pose["velocity_mps"] == pytest.approx([-0.25, 0.5, -0.125])
    h = math.sqrt(0.5)
    assert pose["orientation_wxyz"] == pytest.approx([h, 0.0, 0.0, h])
    # a later sample arriving faster sets the offset; stamps never pass their arrival
    later = conv.pose(odometry(t_us + 20_000), None, arrival + 20_000_000 - 1_500_000, 10)
    assert later["stamp_ns"] == arrival + 20_000_000 - 1_500_000
    # body FRD velocity of a vehicle yawed 90° (nose east): forward is east, world x
    q_east = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    body = conv.pose(odometry(t_us + 40_000, 3, q=q_east, velocity=(1.0, 0.0, 0.0)), None,
                     arrival + 40_000_000, 20)  # fmt: skip
    assert body["velocity_mps"] == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)  # float32 q
    # refused, by field: an unknown velocity frame, an invalid (NaN) estimate, a short payload

    class Sample:
        def __init__(self, payload: bytes) -> None:
            self.payload = SimpleNamespace(to_bytes=lambda: payload)
            self.attachment = None

    for payload in (odometry(t_us, 0), odometry(t_us, position=(math.nan, 0.0, 0.0)),
                    odometry(t_us)[:60], odometry(t_us + 60_000)):  # fmt: skip
        conv.on_sample(Sample(payload))
    assert conv.refused == {"vehicle_odometry.velocity_frame": 1,
                            "vehicle_odometry.position": 1, "vehicle_odometry": 1}  # fmt: skip
    assert conv.status()["poses_published"] == 1 and json.loads(published[0])["stamp_ns"] > 0
