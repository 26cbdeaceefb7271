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


# Found by mutation testing (docs/mutation.md): edges the tests above did not pin.


def test_clamp_speed_edges() -> None:
    assert clamp_speed((3.0, 4.0, 0.0), 5.0) == ((3.0, 4.0, 0.0), False)  # at the limit: as is
    assert clamp_speed((1.0, 0.0, 0.0), 0.5) == ((0.5, 0.0, 0.0), True)  # a unit speed scales
    assert clamp_speed((1.0, 0.0, 0.0), -1.0) == ((0.0, 0.0, 0.0), True)  # never reversed
    assert clamp_speed((0.0, 0.0, 0.0), 0.0) == ((0.0, 0.0, 0.0), False)


def test_lowest_fresh_cap_wins_over_the_last_received_and_holds_to_its_end() -> None:
    w = wd(caps_hold_ns=100 * MS)
    w.on_caps(env.seal_caps(caps_fields(supervisor_id="s2", cap_mps=0.4), KEY), 0, WALL0_NS)
    w.on_caps(env.seal_caps(caps_fields(cap_mps=0.7), KEY), 10 * MS, WALL0_NS)
    assert w.caps_limit_mps(100 * MS) == 0.4  # s2's, exactly at its hold: still fresh
    assert w.caps_limit_mps(100 * MS + 1) == 0.7
    assert w.accepted_caps == 2 and w.caps_refusals == {}
    w.on_command(cmd(velocity_mps=[2.0, 0.0, 0.0]), 20 * MS, WALL0_NS)
    assert w.tick(30 * MS).speed_mps == pytest.approx(0.4)


def test_window_edges_are_inclusive() -> None:
    w = wd(max_age_ns=500 * MS, max_future_ns=100 * MS)
    edge = WALL0_NS - 500 * MS  # exactly max_age old: accepted
    assert isinstance(w.on_command(cmd(seq=3, stamp_ns=edge), 0, WALL0_NS), env.LimitedCommand)
    # the previous command is exactly at the edge of the window: a lower seq is still a replay
    replay = w.on_command(cmd(seq=2, stamp_ns=WALL0_NS), 0, WALL0_NS)
    assert isinstance(replay, env.Refusal) and replay.reason == env.REPLAYED
    assert "seq 2" in replay.detail and replay.supervisor_id == "s1"


def test_setpoints_carry_what_was_applied() -> None:
    w = wd(max_yaw_rate_rps=0.5)
    w.on_caps(env.seal_caps(caps_fields(cap_mps=0.9), KEY), 0, WALL0_NS)
    hover = w.tick(0)
    assert hover.hover is True and hover.yaw_rate_rps == 0.0 and hover.limit_mps == 0.9
    w.on_command(cmd(seq=4, yaw_rate_rps=0.5, velocity_mps=[0.1, 0.0, 0.0]), 0, WALL0_NS)
    sp = w.tick(MS)
    assert sp.hover is False and sp.seq == 4 and not sp.clamped  # yaw at its limit: as is
    w.on_command(cmd(seq=5, yaw_rate_rps=-0.8, velocity_mps=[0.1, 0.0, 0.0]), MS, WALL0_NS)
    sp = w.tick(2 * MS)
    assert sp.clamped is True and sp.yaw_rate_rps == -0.5 and sp.velocity_mps == (0.1, 0.0, 0.0)
    assert w.tick(10_000 * MS).yaw_rate_rps == 0.0  # hover after the TTL: no yaw either


def test_equal_commands_from_two_supervisors_go_to_the_lower_id() -> None:
    w = wd()
    w.on_command(cmd(supervisor_id="s9"), 0, WALL0_NS)
    w.on_command(cmd(supervisor_id="s1"), 0, WALL0_NS)
    assert w.tick(MS).supervisor_id == "s1"


def test_status_names_its_counters() -> None:
    w = wd()
    w.on_command(cmd(), 0, WALL0_NS)
    w.on_caps(env.seal_caps(caps_fields(), KEY), 0, WALL0_NS)
    for _ in range(2):
        w.on_caps(env.seal_caps(caps_fields(seq=9), b"x" * 32), 0, WALL0_NS)
    assert w.status() == {
        "drone_id": "d1",
        "accepted": 1,
        "accepted_caps": 1,
        "refusals": {},
        "caps_refusals": {env.BAD_MAC: 2},
        "authenticated": True,
    }


@pytest.mark.parametrize(
    "bad",
    [{"ttl_ns": 0}, {"max_age_ns": 0}, {"max_future_ns": -1}, {"ttl_ns": -5, "max_age_ns": 0}],
)
def test_config_names_what_is_wrong(bad: dict[str, int]) -> None:
    with pytest.raises(ValueError, match="ttl_ns and max_age_ns must be positive"):
        WatchdogConfig(**bad)  # type: ignore[arg-type]


def test_config_accepts_its_smallest_values() -> None:
    cfg = WatchdogConfig(ttl_ns=1, max_age_ns=1, max_future_ns=0)
    assert (cfg.ttl_ns, cfg.max_age_ns, cfg.max_future_ns) == (1, 1, 0)


# Found by mutation testing (docs/mutation.md, the watchdog's remaining survivors): each test
# kills a mutant the tests above let through.

MONO0_NS = 7_300_000_000_000  # a realistic monotonic clock: hours since boot, not 0


def test_lowest_fresh_cap_on_a_realistic_monotonic_clock() -> None:
    """`now_ns - t` → `now_ns + t` in caps_limit_mps: with receive times near 0 it survived."""
    w = wd(caps_hold_ns=100 * MS)
    t0 = MONO0_NS
    w.on_caps(env.seal_caps(caps_fields(supervisor_id="s1", cap_mps=0.3), KEY), t0, WALL0_NS)
    w.on_caps(env.seal_caps(caps_fields(supervisor_id="s2", cap_mps=1.0), KEY), t0 + MS, WALL0_NS)
    assert w.caps_limit_mps(t0 + 2 * MS) == 0.3  # both fresh: the lowest, not the last received
    assert w.caps_limit_mps(t0 + 100 * MS + 1) == 1.0  # s1's past its hold, s2's still fresh
    assert w.caps_limit_mps(t0 + 500 * MS) == 1.0  # none fresh: the last received


def test_an_expired_supervisor_listed_first_does_not_hide_a_fresh_one() -> None:
    """`continue` → `break` in tick: the first supervisor's expired command ended the search,
    and the drone hovered although another supervisor's command was fresh."""
    w = wd()
    t0 = MONO0_NS
    w.on_command(cmd(supervisor_id="s-old"), t0, WALL0_NS)
    later = WALL0_NS + 400 * MS
    w.on_command(cmd(supervisor_id="s-new", stamp_ns=later), t0 + 400 * MS, later)
    sp = w.tick(t0 + 401 * MS)  # s-old's command is 401 ms old (TTL 250 ms), s-new's 1 ms
    assert not sp.hover and sp.supervisor_id == "s-new"


def test_equal_commands_go_to_the_lower_id_in_either_arrival_order() -> None:
    """The supervisor-id tie-break mutated on one side only (`or ""` → `and ""`, or a
    placeholder id) picks by arrival order instead: the lower id must win both ways."""
    for first, second in (("s1", "s9"), ("s9", "s1")):
        w = wd()
        w.on_command(cmd(supervisor_id=first), MONO0_NS, WALL0_NS)
        w.on_command(cmd(supervisor_id=second), MONO0_NS, WALL0_NS)
        assert w.tick(MONO0_NS + MS).supervisor_id == "s1", (first, second)


def test_last_received_is_the_newest_accepted_command_from_any_supervisor() -> None:
    """Found by mutation testing (no test of the selection reached it; the shim node reports
    it): None before any command, then the newest receive time over supervisors; a refused
    command does not count."""
    w = wd()
    assert w.last_received_ns() is None
    w.on_command(cmd(supervisor_id="s1", seq=1), 7 * MS, WALL0_NS)
    w.on_command(cmd(supervisor_id="s2", seq=1), 9 * MS, WALL0_NS)
    w.on_command(cmd(supervisor_id="s1", seq=2), 8 * MS, WALL0_NS)
    assert w.last_received_ns() == 9 * MS
    refused = w.on_command(cmd(supervisor_id="s2", seq=1), 20 * MS, WALL0_NS)  # a replay
    assert isinstance(refused, env.Refusal) and w.last_received_ns() == 9 * MS
