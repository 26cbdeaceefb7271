"""The pure watchdog: TTL, clamping, arbitration between supervisors, refusals by reason."""

from __future__ import annotations

import math

import pytest

from supervisor.shim import envelope as env
from supervisor.shim.watchdog import (
    COMMAND,
    HOVER_NO_COMMAND,
    HOVER_TTL,
    Watchdog,
    WatchdogConfig,
    clamp_speed,
)
from tests.shim.shim_testkit import KEY, WALL0_NS, caps_fields, command_fields

MS = 1_000_000


def wd(**cfg: object) -> Watchdog:
    return Watchdog("d1", KEY, WatchdogConfig(**cfg))  # type: ignore[arg-type]


def cmd(**overrides: object) -> bytes:
    return env.seal(command_fields(**overrides), KEY)


def test_hover_before_any_command_and_after_ttl() -> None:
    w = wd()
    sp = w.tick(0)
    assert sp.hover and sp.reason == HOVER_NO_COMMAND and sp.velocity_mps == (0.0, 0.0, 0.0)
    assert isinstance(w.on_command(cmd(), 0, WALL0_NS), env.LimitedCommand)
    assert w.tick(250 * MS).reason == COMMAND  # exactly at the TTL: still fresh
    sp = w.tick(250 * MS + 1)
    assert sp.hover and sp.reason == HOVER_TTL
    # a fresh command resumes
    w.on_command(cmd(seq=2, stamp_ns=WALL0_NS + 300 * MS), 300 * MS, WALL0_NS + 300 * MS)
    assert not w.tick(301 * MS).hover


def test_command_over_its_own_cap_and_over_caps_is_clamped_keeping_direction() -> None:
    w = wd()
    w.on_command(cmd(velocity_mps=[3.0, 4.0, 0.0], cap_mps=2.5), 0, WALL0_NS)
    sp = w.tick(MS)
    assert sp.clamped and sp.limit_mps == 2.5
    assert sp.velocity_mps == pytest.approx((1.5, 2.0, 0.0))
    assert isinstance(
        w.on_caps(env.seal_caps(caps_fields(cap_mps=0.5), KEY), MS, WALL0_NS), env.CapsMessage
    )
    sp = w.tick(2 * MS)
    assert sp.speed_mps == pytest.approx(0.5)
    assert sp.velocity_mps[0] / sp.velocity_mps[1] == pytest.approx(0.75)
    # under the cap: unchanged
    w.on_command(cmd(seq=2, velocity_mps=[0.1, 0.0, -0.2]), 3 * MS, WALL0_NS)
    sp = w.tick(4 * MS)
    assert not sp.clamped and sp.velocity_mps == (0.1, 0.0, -0.2)


def test_platform_limits_and_zero_cap() -> None:
    w = wd(max_speed_mps=1.0, max_yaw_rate_rps=0.5)
    w.on_command(cmd(velocity_mps=[0.0, 0.0, 2.0], yaw_rate_rps=-2.0, cap_mps=5.0), 0, WALL0_NS)
    sp = w.tick(MS)
    assert sp.velocity_mps == pytest.approx((0.0, 0.0, 1.0)) and sp.yaw_rate_rps == -0.5
    assert clamp_speed((1.0, 1.0, 1.0), 0.0) == ((0.0, 0.0, 0.0), True)


def test_caps_hold_then_last_cap_received() -> None:
    w = wd(caps_hold_ns=100 * MS)
    assert w.caps_limit_mps(0) is None
    w.on_caps(env.seal_caps(caps_fields(cap_mps=0.7), KEY), 0, WALL0_NS)
    w.on_caps(env.seal_caps(caps_fields(supervisor_id="s2", cap_mps=0.4), KEY), 0, WALL0_NS)
    assert w.caps_limit_mps(MS) == 0.4  # lowest fresh
    w.on_caps(env.seal_caps(caps_fields(seq=2, cap_mps=0.9), KEY), 150 * MS, WALL0_NS)
    assert w.caps_limit_mps(160 * MS) == 0.9  # s2 no longer fresh
    assert w.caps_limit_mps(10_000 * MS) == 0.9  # nothing fresh: the last cap received


def test_two_supervisors_most_restrictive_fresh_wins() -> None:
    w = wd()
    w.on_command(cmd(supervisor_id="a", velocity_mps=[2.0, 0.0, 0.0]), 0, WALL0_NS)
    w.on_command(cmd(supervisor_id="b", velocity_mps=[0.0, -0.5, 0.0]), 10 * MS, WALL0_NS)
    sp = w.tick(20 * MS)
    assert sp.supervisor_id == "b" and sp.velocity_mps == (0.0, -0.5, 0.0)
    # b goes silent: a is the only fresh one, and it is obeyed until its own TTL
    w.on_command(cmd(supervisor_id="a", seq=2, velocity_mps=[2.0, 0.0, 0.0]), 200 * MS, WALL0_NS)
    sp = w.tick(300 * MS)
    assert sp.supervisor_id == "a" and sp.speed_mps == 2.0
    assert w.tick(451 * MS).hover
    # comparing clamped speeds: a's 3 m/s over its 0.2 cap beats b's 1 m/s
    w.on_command(
        cmd(supervisor_id="a", seq=3, velocity_mps=[3.0, 0.0, 0.0], cap_mps=0.2), 500 * MS, WALL0_NS
    )
    w.on_command(cmd(supervisor_id="b", seq=2, velocity_mps=[1.0, 0.0, 0.0]), 500 * MS, WALL0_NS)
    assert w.tick(501 * MS).supervisor_id == "a"


def test_replay_window_and_restart() -> None:
    w = wd(max_age_ns=500 * MS, max_future_ns=100 * MS)
    assert isinstance(w.on_command(cmd(seq=5), 0, WALL0_NS), env.LimitedCommand)
    for seq in (5, 4, 0):
        refused = w.on_command(cmd(seq=seq), MS, WALL0_NS + MS)
        assert isinstance(refused, env.Refusal) and refused.reason == env.REPLAYED
    # another supervisor has its own sequence
    assert isinstance(
        w.on_command(cmd(seq=1, supervisor_id="s2"), MS, WALL0_NS), env.LimitedCommand
    )
    stale = w.on_command(cmd(seq=9, stamp_ns=WALL0_NS - 501 * MS), MS, WALL0_NS)
    future = w.on_command(cmd(seq=9, stamp_ns=WALL0_NS + 101 * MS), MS, WALL0_NS)
    assert isinstance(stale, env.Refusal) and stale.reason == env.STALE
    assert isinstance(future, env.Refusal) and future.reason == env.FUTURE
    # within the window boundaries: accepted
    assert isinstance(
        w.on_command(cmd(seq=6, stamp_ns=WALL0_NS + 100 * MS), MS, WALL0_NS), env.LimitedCommand
    )
    # the supervisor restarts a second later with seq 1: memory has expired, accepted
    later = WALL0_NS + 1_000 * MS
    assert isinstance(
        w.on_command(cmd(seq=1, stamp_ns=later), 1_000 * MS, later), env.LimitedCommand
    )
    # ...but an old captured command is still refused (stale), and so is a resend of seq 1
    old = w.on_command(cmd(seq=7, stamp_ns=WALL0_NS + 50 * MS), 1_000 * MS, later)
    assert isinstance(old, env.Refusal) and old.reason == env.STALE
    again = w.on_command(cmd(seq=1, stamp_ns=later), 1_000 * MS, later)
    assert isinstance(again, env.Refusal) and again.reason == env.REPLAYED
    assert w.refusals == {env.REPLAYED: 4, env.STALE: 2, env.FUTURE: 1}
    assert w.accepted == 4


def test_replay_after_a_backward_clock_step_is_refused_until_stale() -> None:
    """The signer's clock steps back 60 ms between M1 and M2. The replay memory must lapse on
    the highest accepted stamp (M1's), not the last (M2's): M1 replayed while the last stamp has
    already left the window, but M1's has not, is refused, and M1 is stale once it is admitted
    by the lapse."""
    w = wd(max_age_ns=500 * MS, max_future_ns=100 * MS)
    t = WALL0_NS
    m1 = cmd(seq=1, stamp_ns=t)
    m2 = cmd(seq=2, stamp_ns=t - 60 * MS)
    assert isinstance(w.on_command(m1, 0, t), env.LimitedCommand)
    assert isinstance(w.on_command(m2, MS, t + MS), env.LimitedCommand)  # seq rises: accepted
    for at_ms in (440, 441, 470, 499, 500):  # M2 stale-window passed, M1 still in the window
        wall = t + at_ms * MS
        replay = w.on_command(m1, at_ms * MS, wall)
        assert isinstance(replay, env.Refusal) and replay.reason == env.REPLAYED, at_ms
    wall = t + 501 * MS  # the memory lapses only when M1 itself is stale
    late = w.on_command(m1, 501 * MS, wall)
    assert isinstance(late, env.Refusal) and late.reason == env.STALE
    assert w.accepted == 2
    # a supervisor restarting afterwards with seq 1 and a fresh stamp is accepted
    fresh = cmd(seq=1, stamp_ns=wall)
    assert isinstance(w.on_command(fresh, 501 * MS, wall), env.LimitedCommand)


def test_caps_replay_memory_is_on_the_highest_stamp_too() -> None:
    w = wd(max_age_ns=500 * MS, max_future_ns=100 * MS)
    t = WALL0_NS
    c1 = env.seal_caps(caps_fields(seq=1, stamp_ns=t, cap_mps=0.3), KEY)
    c2 = env.seal_caps(caps_fields(seq=2, stamp_ns=t - 60 * MS, cap_mps=0.4), KEY)
    assert isinstance(w.on_caps(c1, 0, t), env.CapsMessage)
    assert isinstance(w.on_caps(c2, MS, t + MS), env.CapsMessage)
    replay = w.on_caps(c1, 450 * MS, t + 450 * MS)
    assert isinstance(replay, env.Refusal) and replay.reason == env.REPLAYED


def test_refused_commands_do_not_change_the_output() -> None:
    w = wd()
    w.on_command(cmd(velocity_mps=[0.2, 0.0, 0.0]), 0, WALL0_NS)
    forged = env.seal(command_fields(seq=2, velocity_mps=[9.0, 0.0, 0.0], cap_mps=9.0), b"x" * 32)
    unsealed = env.seal(command_fields(seq=3, velocity_mps=[9.0, 0.0, 0.0], cap_mps=9.0), None)
    assert isinstance(w.on_command(forged, MS, WALL0_NS), env.Refusal)
    assert isinstance(w.on_command(unsealed, MS, WALL0_NS), env.Refusal)
    assert (
        w.on_caps(env.seal_caps(caps_fields(cap_mps=50.0), b"x" * 32), MS, WALL0_NS).reason
        == env.BAD_MAC
    )  # type: ignore[union-attr]
    assert w.tick(2 * MS).velocity_mps == (0.2, 0.0, 0.0)
    assert w.refusals == {env.BAD_MAC: 1, env.MISSING_MAC: 1}
    assert w.caps_refusals == {env.BAD_MAC: 1}
    assert w.status()["refusals"] == {env.BAD_MAC: 1, env.MISSING_MAC: 1}


def test_config_rejects_nonsense() -> None:
    with pytest.raises(ValueError):
        WatchdogConfig(ttl_ns=0)
    assert math.isclose(WatchdogConfig().ttl_ns / 1e6, 250.0)
