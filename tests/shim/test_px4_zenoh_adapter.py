"""The px4-zenoh adapter in this process on real zenoh sessions over loopback: what it puts on
the vehicle's router tick by tick, and when it stops putting anything (the heartbeat with it).

Topology: a vehicle router (router mode, loopback) that this process observes; the adapter's
vehicle session is its client. A fleet peer listening on loopback and the adapter's fleet
session connected to it; closing that peer is the fleet link's loss.
"""

from __future__ import annotations

import math
import time

from supervisor.shim.px4_zenoh import (
    FLEET_LINK_LOST,
    SETPOINT_FAILED,
    SHARED_VEHICLE_KEYS,
    TYPE_HASH,
    Px4ZenohAdapter,
)
from supervisor.wire import px4_msgs
from supervisor.zenoh_session import open_session
from tests.shim.px4_zenoh_kit import (
    RawRecorder,
    client_config,
    free_ports,
    router_config,
    setpoint_velocity,
)
from tests.shim.shim_testkit import hub_config, wait_for

TS, OCM = px4_msgs.TRAJECTORY_SETPOINT, px4_msgs.OFFBOARD_CONTROL_MODE
SETPOINT_KEY, MODE_KEY = "fmu/in/trajectory_setpoint", "fmu/in/offboard_control_mode"


def vehicle_token(node: str, dds_type: str, topic: str, hash_chunk: str, zid: str) -> str:
    mangled = topic.replace("/", "%")
    return f"@ros2_lv/0/{zid}/0/11/MS/%/%/{node}/%{mangled}/{dds_type}/{hash_chunk}/::,7:,:,:,,"


def test_heartbeat_only_follows_a_sent_setpoint_and_stops_when_it_cannot_be_sent() -> None:
    vport, fport = free_ports(2)
    rec = RawRecorder()
    fleet_conf = client_config(fport)
    fleet_conf.insert_json5("mode", '"peer"')
    with (
        open_session(router_config(vport)) as router,
        open_session(hub_config(fport)) as fleet_hub,
        open_session(fleet_conf) as fleet,
        open_session(client_config(vport)) as vehicle,
    ):
        router.declare_subscriber("0/fmu/in/**", rec)
        assert wait_for(lambda: bool(fleet.info.peers_zid()), 5.0)
        adapter = Px4ZenohAdapter("d1", fleet, vehicle, discovery_s=0.2, fleet_loss_ms=300)
        now = time.monotonic_ns()

        def tick(velocity: tuple[float, float, float] | None = None) -> tuple[int, int]:
            """One tick; then how many setpoints and heartbeats the router has seen."""
            nonlocal now
            now += 50_000_000
            if velocity is None:
                adapter.hover(now)
            else:
                adapter.send_velocity(velocity, 0.1, now)
            sent = (adapter.setpoints_sent, adapter.heartbeats_sent)

            def seen() -> tuple[int, int]:
                return len(rec.get(SETPOINT_KEY)), len(rec.get(MODE_KEY))

            # the router has seen exactly what the adapter says it put, however slow the box
            assert wait_for(lambda: seen() == sent, 10.0), (seen(), sent)
            time.sleep(0.02)
            assert seen() == sent, (seen(), sent)
            return sent

        def released(prefix: str | None) -> bool:
            """Tick once; whether the adapter is now released for `prefix` (None: streaming)."""
            tick()
            reason = adapter.release_reason
            if prefix is None:
                return reason is None
            return reason is not None and reason.startswith(prefix)

        def assert_silent() -> None:
            before = tick()
            time.sleep(0.1)
            assert tick() == before, "released, yet the router saw setpoints or heartbeats"

        try:
            # world (east 0.5, north 1.0, up 0.25) goes out as NED (1.0, 0.5, -0.25)
            tick((0.5, 1.0, 0.25))
            assert wait_for(lambda: len(rec.get(MODE_KEY)) == 1, 5.0)
            (_, _, key, payload) = rec.get(SETPOINT_KEY)[0]
            assert key == px4_msgs.key(TS)
            velocity, yawspeed, position_nan = setpoint_velocity(payload)
            assert velocity == (1.0, 0.5, -0.25) and math.isclose(yawspeed, -0.1, rel_tol=1e-6)
            assert position_nan  # velocity control: position NaN
            assert rec.get(MODE_KEY)[0][3] == px4_msgs.encode_offboard_velocity_mode()
            assert adapter.release_reason is None
            assert tick() == (2, 2)

            # the setpoint's put fails: no heartbeat in that tick; declared afresh, both resume
            adapter._publishers[TS]._pub.undeclare()
            assert tick() == (2, 2)
            assert adapter.release_reason is not None
            assert adapter.release_reason.startswith(SETPOINT_FAILED)
            assert wait_for(lambda: tick() == (3, 3), 2.0, poll_s=0.0)
            assert adapter.release_reason is None

            # a non-finite setpoint is never sent, nor the heartbeat with it
            assert tick((math.nan, 0.0, 0.0)) == (3, 3)
            assert adapter.release_reason.startswith(SETPOINT_FAILED)  # type: ignore[union-attr]

            # two PX4 nodes read the setpoint key: one put would move both; nothing is sent
            computed = px4_msgs.TYPE_HASHES[TS]
            lv = router.liveliness()
            tokens = [
                lv.declare_token(vehicle_token(f"px4_{n}", TS, SETPOINT_KEY, computed, f"z{n}"))
                for n in ("a", "b")
            ]
            assert wait_for(lambda: released(SHARED_VEHICLE_KEYS), 3.0, poll_s=0.0)
            assert_silent()
            tokens.pop().undeclare()
            assert wait_for(lambda: released(None), 3.0, poll_s=0.0)

            # a Humble build's keys are taken from its tokens
            tokens.pop().undeclare()
            humble = [
                lv.declare_token(vehicle_token("px4_a", t, k, "TypeHashNotSupported", "za"))
                for t, k in ((TS, SETPOINT_KEY), (OCM, MODE_KEY))
            ]
            expected = {
                f"0/{SETPOINT_KEY}/{TS}/TypeHashNotSupported",
                f"0/{MODE_KEY}/{OCM}/TypeHashNotSupported",
            }

            def humble_keys() -> set[str]:
                return {s[2] for s in rec.get("TypeHashNotSupported")}

            # the two tokens are discovered one at a time: until both keys are sent on
            assert wait_for(lambda: tick() and humble_keys() >= expected, 3.0, poll_s=0.0)
            assert humble_keys() == expected
            assert adapter.type_hash_sources[TS] == "discovered"
            # a hash of another layout: refused, so nothing is sent
            humble.pop(0).undeclare()
            other = "RIHS01_" + "ab" * 32
            humble.append(lv.declare_token(vehicle_token("px4_a", TS, SETPOINT_KEY, other, "za")))
            assert wait_for(lambda: released(TYPE_HASH), 3.0, poll_s=0.0)
            assert "not the layout this shim encodes" in adapter.release_reason  # type: ignore[operator]
            assert_silent()
            for t in humble:
                t.undeclare()
            assert wait_for(lambda: released(None), 3.0, poll_s=0.0)

            # the fleet link goes: hover goes on until fleet_loss_ms, then nothing at all
            fleet_hub.close()
            assert wait_for(lambda: not fleet.info.peers_zid(), 5.0)
            sent = tick()
            assert adapter.release_reason is None  # within fleet_loss_ms of the last link
            for _ in range(6):  # 300 ms more on the adapter's clock
                last = tick()
            assert adapter.release_reason == FLEET_LINK_LOST
            time.sleep(0.2)
            assert len(rec.get(MODE_KEY)) == last[1] and last[1] <= sent[1] + 6
            assert tick() == last  # released: nothing more
            status = adapter.status()
            assert status["streaming"] is False and status["releases"] >= 5
        finally:
            adapter.close()
