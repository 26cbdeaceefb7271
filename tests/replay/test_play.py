"""`fleetsafe play` republishes a log's inputs onto zenoh as wire-contract JSON."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

from replay.play import inputs, open_session, play
from supervisor.core.clock import ManualClock
from supervisor.wire import json_codec


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_play_republishes_every_input_over_zenoh(small_log: Path) -> None:
    logged = list(inputs([small_log]))
    expected = sum(1 for _, v in logged if type(v).__name__ != "Rejected")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    received: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:  # type: ignore[no-untyped-def]
        with lock:
            received.append((str(sample.key_expr), sample.payload.to_bytes()))

    sub_session = open_session("peer", [], [endpoint])
    try:
        sub = sub_session.declare_subscriber("fleetsafe/**", on_sample)
        pub_session = open_session("peer", [endpoint], [])
        try:
            time.sleep(0.5)  # let the peers connect
            pubs: dict = {}

            def put(key: str, payload: bytes) -> None:
                if key not in pubs:
                    pubs[key] = pub_session.declare_publisher(key)
                pubs[key].put(payload)

            clock = ManualClock(2_000_000_000_000_000_000)
            stats = play([small_log], put, rate=30.0, clock=clock)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                with lock:
                    if len(received) >= expected:
                        break
                time.sleep(0.05)
            for p in pubs.values():
                p.undeclare()
        finally:
            pub_session.close()
        sub.undeclare()
    finally:
        sub_session.close()
    assert sum(stats.published.values()) == expected
    assert stats.wall_s < stats.log_span_s  # faster than real time
    assert len(received) == expected
    poses = [(k, p) for k, p in received if k.endswith("/pose")]
    assert {k for k, _ in poses} == {"fleetsafe/drone/d00/pose", "fleetsafe/drone/d01/pose"}
    _key, payload = poses[0]
    pose = json_codec.decode_pose(payload, "d00", clock.now_ns(), 10**9)
    first = next(v for _, v in logged if type(v).__name__ == "Pose" and v.drone_id == "d00")
    assert pose.position_m == first.position_m
    # restamped to the publishing clock, keeping the logged stamp-to-arrival latency
    assert pose.stamp_ns == clock.now_ns() - 2_000_000
    assert any(k == "fleetsafe/detections/cam" for k, _ in received)
