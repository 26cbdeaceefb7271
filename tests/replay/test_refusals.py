"""Nothing unsaid: every refused input counted per kind, field and drone (summary and JSON),
shortened lists say so, and refusals are written in non-decreasing log time per channel."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from replay.audit.run import audit_logs
from replay.audit.text import summary
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.core.clock import ManualClock
from supervisor.core.inputs import Rejected
from supervisor.recording.config import RecorderConfig
from supervisor.recording.recorder import Recorder
from tests.replay.conftest import START_NS

PERIOD_NS = 20_000_000


@pytest.fixture(scope="module")
def attacked_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 s of 3 drones, each tick with refusals stamped slightly out of order, as the service's
    ingest threads can hand them over."""
    out = tmp_path_factory.mktemp("attacked")
    clock = ManualClock(START_NS)
    fleet = SyntheticFleet(ScenarioSpec(n_drones=3, faults=False), START_NS)
    rec = Recorder(RecorderConfig(directory=out, flush_interval_s=10.0), fleet.session_info(),
                   clock=clock, session_id="attacked")  # fmt: skip
    for k in range(100):
        now = START_NS + k * PERIOD_NS
        clock.set(now)
        for j, back_ns in enumerate((0, 190_000, 50_000)):  # up to 0.19 ms backwards
            d = f"d0{j}"
            key = f"fleetsafe/drone/{d}/pose"
            bad_key = Rejected(key, None, None, "pose: key: unauthenticated payload")
            rec.on_input("rejected", key, now - back_ns, bad_key)
            if k % 2 == 0:
                cmd_key = f"fleetsafe/drone/{d}/cmd_vel"
                bad = Rejected(cmd_key, d, None, "cmd_vel: velocity_mps: must be 3 finite numbers")
                rec.on_input("rejected", cmd_key, now - back_ns, bad)
        fleet.step(rec, now)
        if k % 25 == 24:
            rec.flush()
    rec.close()
    (path,) = rec.stats().files
    return path


def test_refusals_are_counted_per_kind_field_and_drone(attacked_log: Path) -> None:
    result = audit_logs([attacked_log])
    rf = result.report["refused_inputs"]
    assert rf["count"] == 300 + 150
    assert rf["by_kind"] == {"pose": 300, "cmd_vel": 150}
    assert rf["by_field"] == {"pose.key": 300, "cmd_vel.velocity_mps": 150}
    assert rf["by_drone"] == {
        **{f"key fleetsafe/drone/d0{j}/pose": 100 for j in range(3)},
        **{f"d0{j}": 50 for j in range(3)},
    }
    assert sum(g["count"] for g in rf["groups"]) == rf["count"]
    text = summary(result.report)
    assert "refused inputs: 450" in text
    assert "by field: cmd_vel.velocity_mps 150, pose.key 300" in text
    assert "50 x cmd_vel.velocity_mps from d00" in text


def test_refusals_are_written_in_non_decreasing_log_time_per_channel(attacked_log: Path) -> None:
    last: dict[str, int] = {}
    recv_went_back = 0
    with open(attacked_log, "rb") as f:
        from mcap_protobuf.decoder import DecoderFactory

        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        prev_recv = 0
        for _s, ch, msg, dec in reader.iter_decoded_messages(log_time_order=False):
            assert msg.log_time >= last.get(ch.topic, 0), ch.topic
            last[ch.topic] = msg.log_time
            if ch.topic == "/fleetsafe/rejected":
                recv_went_back += dec.recv_ns < prev_recv
                prev_recv = dec.recv_ns
                assert msg.log_time >= dec.recv_ns  # written at or after its arrival
    assert recv_went_back > 0  # the true arrival times are kept, out of order as they came


def test_shortened_lists_say_how_many_and_where_the_rest_is(tmp_path: Path) -> None:
    from tests.replay.conftest import SCENARIO

    rep = audit_logs([SCENARIO]).report
    rep["gaps"]["gaps"] = [dict(rep["gaps"]["gaps"][0]) for _ in range(12)]
    rep["gaps"]["count"] = 12
    rep["stale_inputs"]["episodes"] = rep["stale_inputs"]["episodes"] * 7
    rep["stale_inputs"]["count"] = len(rep["stale_inputs"]["episodes"])
    text = summary(rep)
    assert "(8 of 12 shown; all in the JSON: gaps.gaps)" in text
    assert f"(10 of {rep['stale_inputs']['count']} shown; all in the JSON" in text
    rep["gaps"]["count"] = 150  # the JSON keeps the first 100 gaps
    rep["gaps"]["gaps"] = rep["gaps"]["gaps"] * 9
    assert "(8 of 150 shown; the first 108 in the JSON" in summary(rep)
