"""ShardedTransport over the in-memory bus: a shard sees and publishes only its drones."""

from __future__ import annotations

from supervisor.core.clock import ManualClock
from supervisor.deploy.membership import ShardMembership
from supervisor.deploy.sharded_transport import ShardedTransport, drone_resolver
from supervisor.service.transport import Bus, InMemoryTransport
from supervisor.wire import keys

JSON_DRONES = [f"d{i}" for i in range(20)]
ROS = [(f"r{i}", f"robots/r{i}") for i in range(10)]


def test_inputs_and_outputs_of_other_shards_drones_are_dropped():
    bus = Bus()
    clock = ManualClock(0)
    all_ids = JSON_DRONES + [d for d, _ in ROS]
    m = ShardMembership("s1", all_ids, clock, handoff_s=0.0)
    resolve = drone_resolver(ROS)
    t = ShardedTransport(InMemoryTransport(bus), m, clock, resolve)
    seen: list[str] = []
    t.subscribe("**", lambda k, p: seen.append(k))
    outside: list[str] = []
    InMemoryTransport(bus).subscribe("**", lambda k, p: outside.append(k))
    out_keys = [keys.cmd_vel_limited(d) for d in JSON_DRONES]
    out_keys += [keys.ros_cmd_vel_limited(ns) for _, ns in ROS]
    in_keys = [keys.pose(d) for d in JSON_DRONES] + [keys.ros_odom(ns) for _, ns in ROS]
    puts = [t.publisher(k, cdr=k.startswith("robots")) for k in out_keys]
    others = InMemoryTransport(bus)

    def traffic() -> None:
        seen.clear()
        outside.clear()
        for k in [*in_keys, keys.detections("cam")]:
            others.publisher(k)(b"{}")
        for put in puts:
            put(b"{}")

    traffic()
    assert set(in_keys) <= set(seen) and set(out_keys) <= set(outside)
    for s in ("s2", "s3", "s4", "s5"):
        m.joined(s)
    mine = m.owned_ids()
    assert 0 < len(mine) < len(all_ids)
    traffic()
    for key in in_keys:
        assert (key in seen) == (resolve(key) in mine), key
    for key in out_keys:
        assert (key in outside) == (resolve(key) in mine), key
    assert keys.detections("cam") in seen  # detections always pass
    lost = len(all_ids) - len(mine)
    assert t.dropped_outputs == lost and t.dropped_inputs == lost
    assert resolve("fleetsafe/detections/cam") is None
