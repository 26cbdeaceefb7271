"""The drone-side watchdog: pure logic, every clock reading passed in.

Two clocks are injected, both as integer nanoseconds: `now_ns` is the drone's monotonic clock
(receive times and the time-to-live, immune to wall-clock steps) and `wall_ns` is the drone's
wall clock (Unix ns, compared with the supervisor's `stamp_ns` for the acceptance window).

Acceptance of a limited command, in order:
1. the envelope: JSON, MAC under this drone's key, drone id, members (`envelope.open_envelope`);
2. the window: `wall_ns - max_age_ns <= stamp_ns <= wall_ns + max_future_ns`;
3. replay: `seq` strictly greater than the highest accepted from the same supervisor. That memory
   is kept per supervisor on the highest accepted `seq` and the highest accepted `stamp_ns`, and
   dropped only once that highest stamp has left the window. Every message accepted before then
   is stamped at or below it, so it is refused as stale: the lapse never readmits a message seen
   before, even when the signer's clock stepped backwards between two messages. A restarted
   supervisor whose seq starts again is accepted once its previous messages are all stale.
Caps go through the same three steps with their own sequence memory.

Output on each tick: the most restrictive fresh command (received within `ttl_ns`), each
candidate first clamped, direction kept, to the lowest of its own `cap_mps`, the cap of the last
caps received and the optional platform limit; with no fresh command, hover (zero velocity).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import TypeVar

from supervisor.shim import envelope as env

_M = TypeVar("_M", env.LimitedCommand, env.CapsMessage)

HOVER_NO_COMMAND = "no_command_yet"
HOVER_TTL = "ttl_expired"
COMMAND = "command"


@dataclass(frozen=True, slots=True)
class WatchdogConfig:
    ttl_ns: int = 250_000_000
    max_age_ns: int = 500_000_000  # a stamp older than this on the drone's wall clock is stale
    max_future_ns: int = 100_000_000  # a stamp further ahead than this is refused
    caps_hold_ns: int = 1_000_000_000  # caps from a supervisor count as fresh this long
    max_speed_mps: float | None = None  # optional platform limit applied to every command
    max_yaw_rate_rps: float | None = None

    def __post_init__(self) -> None:
        if self.ttl_ns <= 0 or self.max_age_ns <= 0 or self.max_future_ns < 0:
            raise ValueError("ttl_ns and max_age_ns must be positive, max_future_ns non-negative")


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What the autopilot is told on one tick (world frame: x, y horizontal, z up)."""

    velocity_mps: tuple[float, float, float]
    yaw_rate_rps: float
    hover: bool
    reason: str  # COMMAND, HOVER_TTL or HOVER_NO_COMMAND; "stop"/"stop_land" (stop_obey.py)
    supervisor_id: str | None = None
    seq: int | None = None
    limit_mps: float | None = None  # the clamp that was applied
    clamped: bool = False
    stop_id: str | None = None  # the operator stop that this setpoint obeys

    @property
    def speed_mps(self) -> float:
        return math.sqrt(sum(v * v for v in self.velocity_mps))


@dataclass(slots=True)
class _Accepted:
    max_seq: int  # the highest accepted seq from one supervisor
    max_stamp_ns: int  # the highest accepted stamp, which need not be the last one's


@dataclass(slots=True)
class _SeqWindow:
    """Per-supervisor replay memory for one message kind."""

    last: dict[str, _Accepted] = field(default_factory=dict)

    def check(self, sid: str, seq: int, stamp_ns: int, wall_ns: int, cfg: WatchdogConfig) -> str:
        if stamp_ns < wall_ns - cfg.max_age_ns:
            return env.STALE
        if stamp_ns > wall_ns + cfg.max_future_ns:
            return env.FUTURE
        prev = self.last.get(sid)
        if (
            prev is not None
            and prev.max_stamp_ns >= wall_ns - cfg.max_age_ns
            and seq <= prev.max_seq
        ):
            return env.REPLAYED
        return ""

    def accept(self, sid: str, seq: int, stamp_ns: int, wall_ns: int, cfg: WatchdogConfig) -> None:
        """Remember an accepted message: the highest seq and stamp, restarted after a lapse."""
        prev = self.last.get(sid)
        if prev is None or prev.max_stamp_ns < wall_ns - cfg.max_age_ns:
            self.last[sid] = _Accepted(seq, stamp_ns)
        else:
            prev.max_seq = max(prev.max_seq, seq)
            prev.max_stamp_ns = max(prev.max_stamp_ns, stamp_ns)


def clamp_speed(
    velocity_mps: tuple[float, float, float], limit_mps: float
) -> tuple[tuple[float, float, float], bool]:
    """Scale `velocity_mps` down to `limit_mps` keeping its direction; (velocity, was_clamped)."""
    speed = math.sqrt(sum(v * v for v in velocity_mps))
    if speed <= limit_mps:
        return velocity_mps, False
    if limit_mps <= 0.0 or speed == 0.0:
        return (0.0, 0.0, 0.0), True
    k = limit_mps / speed
    return (velocity_mps[0] * k, velocity_mps[1] * k, velocity_mps[2] * k), True


class Watchdog:
    """Authenticates, remembers and arbitrates limited commands for one drone."""

    def __init__(self, drone_id: str, keys: env.Keys, config: WatchdogConfig | None = None):
        self.drone_id = drone_id
        self.keys = keys
        self.config = config or WatchdogConfig()
        self.commands: dict[str, tuple[env.LimitedCommand, int]] = {}  # sid -> (cmd, received)
        self.caps: dict[str, tuple[env.CapsMessage, int]] = {}
        self.last_caps: env.CapsMessage | None = None
        self._cmd_seq = _SeqWindow()
        self._caps_seq = _SeqWindow()
        self.accepted = 0
        self.accepted_caps = 0
        self.refusals: Counter[str] = Counter()
        self.caps_refusals: Counter[str] = Counter()

    def on_command(
        self, payload: bytes, now_ns: int, wall_ns: int
    ) -> env.LimitedCommand | env.Refusal:
        """Handle one limited-command payload; the result says whether it was accepted."""
        opened = self._admit(
            env.open_envelope(payload, self.keys, self.drone_id), self._cmd_seq, wall_ns
        )
        if isinstance(opened, env.Refusal):
            self.refusals[opened.reason] += 1
            return opened
        self.commands[opened.supervisor_id] = (opened, now_ns)
        self.accepted += 1
        return opened

    def on_caps(self, payload: bytes, now_ns: int, wall_ns: int) -> env.CapsMessage | env.Refusal:
        """Handle one caps payload; an accepted cap clamps every later command."""
        opened = self._admit(
            env.open_caps(payload, self.keys, self.drone_id), self._caps_seq, wall_ns
        )
        if isinstance(opened, env.Refusal):
            self.caps_refusals[opened.reason] += 1
            return opened
        self.caps[opened.supervisor_id] = (opened, now_ns)
        self.last_caps = opened
        self.accepted_caps += 1
        return opened

    def _admit(self, opened: _M | env.Refusal, table: _SeqWindow, wall_ns: int) -> _M | env.Refusal:
        """The window and replay checks, shared by commands and caps; records the accepted seq."""
        if isinstance(opened, env.Refusal):
            return opened
        why = table.check(opened.supervisor_id, opened.seq, opened.stamp_ns, wall_ns, self.config)
        if why:
            return env.Refusal(
                why, f"seq {opened.seq} stamp_ns {opened.stamp_ns}", opened.supervisor_id
            )
        table.accept(opened.supervisor_id, opened.seq, opened.stamp_ns, wall_ns, self.config)
        return opened

    def last_received_ns(self) -> int | None:
        """Monotonic receive time of the newest accepted command, from any supervisor."""
        return max((t for _, t in self.commands.values()), default=None)

    def caps_limit_mps(self, now_ns: int) -> float | None:
        """The lowest fresh cap over supervisors; else the last cap received; None if never."""
        fresh = [c.cap_mps for c, t in self.caps.values() if now_ns - t <= self.config.caps_hold_ns]
        if fresh:
            return min(fresh)
        return self.last_caps.cap_mps if self.last_caps is not None else None

    def tick(self, now_ns: int) -> Setpoint:
        """The setpoint to send now: the most restrictive fresh command, or hover."""
        cfg = self.config
        caps_limit = self.caps_limit_mps(now_ns)
        best: Setpoint | None = None
        for sid, (cmd, received_ns) in self.commands.items():
            if now_ns - received_ns > cfg.ttl_ns:
                continue
            limits = [cmd.cap_mps]
            if caps_limit is not None:
                limits.append(caps_limit)
            if cfg.max_speed_mps is not None:
                limits.append(cfg.max_speed_mps)
            limit = min(limits)
            velocity, clamped = clamp_speed(cmd.velocity_mps, limit)
            yaw = cmd.yaw_rate_rps
            if cfg.max_yaw_rate_rps is not None and abs(yaw) > cfg.max_yaw_rate_rps:
                yaw = math.copysign(cfg.max_yaw_rate_rps, yaw)
                clamped = True
            candidate = Setpoint(velocity, yaw, False, COMMAND, sid, cmd.seq, limit, clamped)
            if best is None or _more_restrictive(candidate, best):
                best = candidate
        if best is not None:
            return best
        reason = HOVER_TTL if self.commands else HOVER_NO_COMMAND
        return Setpoint((0.0, 0.0, 0.0), 0.0, True, reason, limit_mps=caps_limit)

    def status(self) -> dict[str, object]:
        """Counters for the status message and the exit summary (JSON-ready)."""
        return {
            "drone_id": self.drone_id,
            "accepted": self.accepted,
            "accepted_caps": self.accepted_caps,
            "refusals": dict(self.refusals),
            "caps_refusals": dict(self.caps_refusals),
            "authenticated": self.keys is not None,
        }


def _more_restrictive(a: Setpoint, b: Setpoint) -> bool:
    """Lower speed wins; ties go to the lower yaw rate, then to the supervisor id (determinism)."""
    key_a = (a.speed_mps, abs(a.yaw_rate_rps), a.supervisor_id or "")
    key_b = (b.speed_mps, abs(b.yaw_rate_rps), b.supervisor_id or "")
    return key_a < key_b
