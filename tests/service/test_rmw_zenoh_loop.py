"""rmw_zenoh drones in the decision loop (in-memory transport, manual clock) and in the config."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from supervisor.core.clock import ManualClock
from supervisor.deploy import acl, shard
from supervisor.service.config import ConfigError, parse_config
from supervisor.service.process import write_config
from supervisor.service.rmw_graph import RmwGraph
from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import Bus, InMemoryTransport
from supervisor.wire import cdr, keys, rmw_zenoh

T0 = 1_800_000_000_000_000_000
GID = bytes(range(16))
ODOM_KEY = keys.rmw_odom(3, "drone1", "jazzy")
CMD_KEY = keys.rmw_cmd_vel(3, "drone1", "jazzy")
LIMITED_KEY = keys.rmw_cmd_vel_limited(3, "drone1", "jazzy")


class RmwRig:
    def __init__(self, distro: str = "jazzy") -> None:
        self.config = parse_config(
            {
                "drones": [
                    {"id": "j1"},
                    {
                        "id": "d1",
                        "codec": "rmw_zenoh",
                        "ros_namespace": "drone1",
                        "ros_domain_id": 3,
                        "ros_distro": distro,
                    },
                ],
            }
        )
        self.bus = Bus()
        self.clock = ManualClock(T0)
        self.sup = Supervisor(self.config, InMemoryTransport(self.bus), self.clock)
        self.sup.connect()
        self.client = InMemoryTransport(self.bus)
        self.out: list[tuple[str, bytes, bytes | None]] = []
        self.client.subscribe_attached("**", lambda k, p, a: self.out.append((k, p, a)))
        self.seq = 0

    def put(self, key: str, payload: bytes, attachment: bytes | None = b"auto") -> None:
        if attachment == b"auto":
            self.seq += 1
            attachment = rmw_zenoh.encode_attachment(self.seq, self.clock.now_ns(), GID)
        self.client.attached_publisher(key)(payload, attachment)  # type: ignore[arg-type]

    def odom(self, key: str = ODOM_KEY, attachment: bytes | None = b"auto") -> None:
        o = cdr.Odometry(
            self.clock.now_ns(), "map", "base", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0),
            cdr.Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        )  # fmt: skip
        self.put(key, cdr.encode_odometry(o), attachment)

    def cmd(self, vx: float, key: str = CMD_KEY, attachment: bytes | None = b"auto") -> None:
        self.put(key, cdr.encode_twist(cdr.Twist((vx, 0.0, 0.0), (0.0, 0.0, 0.2))), attachment)

    def limited(self, key: str = LIMITED_KEY) -> list[tuple[bytes, bytes | None]]:
        return [(p, a) for k, p, a in self.out if k == key]


def test_twist_in_limited_twist_out_on_rmw_keys_with_attachments() -> None:
    rig = RmwRig()
    for _ in range(3):
        rig.odom()
        rig.cmd(0.3)
        rig.sup.step(tick=False)
        rig.clock.advance(10_000_000)
    got = rig.limited()
    assert len(got) == 3
    atts = []
    for payload, att in got:
        t = cdr.decode_twist(payload)
        assert 0.0 < t.linear[0] <= 0.3 and t.angular == (0.0, 0.0, 0.2)
        assert att is not None
        atts.append(rmw_zenoh.decode_attachment(att))
    assert [a.sequence for a in atts] == [1, 2, 3]
    graph = rig.sup.rmw
    assert graph is not None
    assert {a.gid for a in atts} == {graph.limited["d1"].gid}
    assert rmw_zenoh.gid_of(graph.limited["d1"].token) == graph.limited["d1"].gid
    assert all(abs(a.source_time - rig.clock.now_ns()) < 10**18 for a in atts)  # epoch ns
    assert rig.sup.rejections.total == 0


def test_samples_without_an_attachment_are_accepted() -> None:
    rig = RmwRig()
    rig.odom(attachment=None)
    rig.cmd(0.3, attachment=None)
    rig.sup.step(tick=False)
    ((payload, _),) = rig.limited()
    assert cdr.decode_twist(payload).linear[0] > 0.0
    assert rig.sup.rejections.total == 0


def test_malformed_attachment_refused_by_name_and_answered_with_zero() -> None:
    rig = RmwRig()
    rig.odom()
    rig.cmd(0.3, attachment=b"\x01" * 20)
    rig.sup.step(tick=False)
    ((payload, _),) = rig.limited()
    assert cdr.decode_twist(payload).linear == (0.0, 0.0, 0.0)
    assert rig.sup.rejections.by_field["cmd_vel:attachment"] == 1
    assert "20 bytes" in rig.sup.rejections.last[CMD_KEY]
    # a pose with a bad attachment leaves the drone without a valid pose
    rig.odom(attachment=b"")
    rig.cmd(0.3)
    rig.sup.step(tick=False)
    assert cdr.decode_twist(rig.limited()[-1][0]).linear == (0.0, 0.0, 0.0)
    assert rig.sup.rejections.by_field["pose:attachment"] == 1


def test_other_domain_or_hash_or_bridge_key_is_not_this_drone() -> None:
    rig = RmwRig()
    rig.odom()
    rig.cmd(0.3, key=keys.rmw_cmd_vel(0, "drone1", "jazzy"))  # domain 0, not 3
    rig.cmd(0.3, key=keys.rmw_cmd_vel(3, "drone1", "humble"))  # no type hash
    rig.cmd(0.3, key=keys.ros_cmd_vel("drone1"))  # the bridge's key
    rig.sup.step(tick=False)
    assert rig.limited() == []  # nothing fleetsafe subscribes to


def test_humble_keys_carry_no_type_hash() -> None:
    rig = RmwRig("humble")
    odom, cmd = (keys.rmw_odom(3, "drone1", "humble"), keys.rmw_cmd_vel(3, "drone1", "humble"))
    assert cmd.endswith("/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported")
    rig.odom(key=odom)
    rig.cmd(0.3, key=cmd)
    rig.sup.step(tick=False)
    assert len(rig.limited(keys.rmw_cmd_vel_limited(3, "drone1", "humble"))) == 1


def test_input_keys_are_the_exact_rmw_keys() -> None:
    rig = RmwRig()
    assert rig.sup._input_keys() == [
        keys.pose("j1"), keys.cmd_vel("j1"), ODOM_KEY, CMD_KEY,
    ]  # fmt: skip


def test_graph_endpoints_and_gids() -> None:
    rig = RmwRig()
    graph = RmwGraph(rig.config, "aac3178e146ba6f1fc6e6a4085e77f21")
    (node,) = graph.nodes.values()
    assert node.token() == "@ros2_lv/3/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/fleetsafe_sup_1"
    assert [(e.kind, e.topic, e.key) for e in graph.endpoints] == [
        ("MS", "/drone1/odom", ODOM_KEY),
        ("MS", "/drone1/cmd_vel", CMD_KEY),
        ("MP", "/drone1/cmd_vel_limited", LIMITED_KEY),
    ]
    assert graph.endpoints[2].token.startswith(
        "@ros2_lv/3/aac3178e146ba6f1fc6e6a4085e77f21/0/3/MP/%/%/fleetsafe_sup_1/"
        "%drone1%cmd_vel_limited/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16"
    )
    assert len({e.gid for e in graph.endpoints}) == 3


@pytest.mark.parametrize(
    ("drone", "words"),
    [
        ({"codec": "rmw_zenoh"}, "ros_namespace: required when codec = 'rmw_zenoh'"),
        ({"codec": "ros2", "ros_namespace": "a", "ros_domain_id": 1}, "ros_domain_id: only"),
        ({"ros_distro": "jazzy"}, "ros_distro: only for codec = 'rmw_zenoh'"),
        ({"codec": "rmw_zenoh", "ros_namespace": "a", "ros_domain_id": 233}, "less than or"),
        ({"codec": "rmw_zenoh", "ros_namespace": "a", "ros_distro": "iron"}, "ros_distro"),
    ],
)
def test_config_errors_name_the_field(drone: dict[str, object], words: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config({"drones": [{"id": "x", **drone}]}, "fleet.toml")
    assert words in str(err.value) and "fleet.toml" in str(err.value)


def test_one_namespace_in_two_domains_is_two_drones() -> None:
    rmw = {"codec": "rmw_zenoh", "ros_namespace": "px4"}
    cfg = parse_config(
        {"drones": [{"id": "a", **rmw, "ros_domain_id": 1}, {"id": "b", **rmw, "ros_domain_id": 2}]}
    )
    assert [d.domain_id for d in cfg.drones] == [1, 2]
    with pytest.raises(ConfigError, match=r"drones\[1\].ros_namespace: .* is also drones\[0\]"):
        parse_config({"drones": [{"id": "a", **rmw}, {"id": "b", **rmw}]})


def test_tokens_declared_with_the_service_and_removed_on_close() -> None:
    rig = RmwRig()
    graph = rig.sup.rmw
    assert graph is not None and len(graph.tokens()) == 4  # node + 3 endpoints
    assert set(graph.tokens()) <= rig.bus.tokens
    rig.sup.transport.close()
    assert not set(graph.tokens()) & rig.bus.tokens


def test_acl_and_shards_refuse_rmw_drones_they_cannot_serve(tmp_path: Path) -> None:
    cfg = RmwRig().config
    with pytest.raises(ValueError, match="'rmw_zenoh' is not supported by acl yet"):
        acl.principals(cfg)
    path = write_config(cfg, tmp_path / "fleet.toml")
    args = argparse.Namespace(config=path, supervisor_id="s2", connect=[], record=None)
    with pytest.raises(ValueError, match="'rmw_zenoh' is not supported by shards yet"):
        shard.shard_config(args)
