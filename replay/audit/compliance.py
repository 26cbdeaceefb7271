"""Command compliance (every output within its cap) and state compliance (the measured speed
within the cap once the drone has had time to respond)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

# |limited| is computed from the logged vector; allow for the norm's rounding only.
OUTPUT_TOLERANCE_MPS = 1e-9


@dataclass
class CommandCompliance:
    decisions: int = 0
    violations: int = 0
    # of the violations, the outputs over the cap logged with them: the others exceed only the
    # cap recomputed from the logged inputs, which records the recorder dropped can explain
    over_logged_cap: int = 0
    reproduced: int = 0
    mismatched: int = 0
    examples: list[dict[str, Any]] = field(default_factory=list)
    mismatch_examples: list[dict[str, Any]] = field(default_factory=list)
    # drone -> [violations, decisions not reproduced], for the drones with any
    by_drone: dict[str, list[int]] = field(default_factory=dict)
    # Runs of records the recorder dropped (RecorderDropsBegin to RecorderResync,
    # supervisor/recording/drop_runs.py): a row inside one may have been decided on inputs the
    # log lacks. Of the violations, those inside a run and within the cap logged with them;
    # of the decisions not reproduced, those inside a run.
    drop_runs: int = 0
    drop_resyncs: int = 0
    decisions_in_drop_runs: int = 0
    violations_in_drop_runs: int = 0
    different_in_drop_runs: int = 0
    in_drop_run: bool = False  # between a run's begin and its resync, as read so far
    lost_with_writer: int = 0  # of the drops, the items lost with writers (their RecorderGaps)
    writer_failures: list[str] = field(default_factory=list)  # why each writer was lost
    marks_drops: bool = True  # every session read marks its runs (False: a log from before)

    def on_recorder_drops(self, begin: bool, lost_with_writer: int = 0, why: str = "") -> None:
        """A run begins (a `RecorderDropsBegin`, or a restarted writer's `RecorderGap`, which
        counts the items lost with the writer before it and says why) or ends (a resync)."""
        if begin:
            # a file rotated inside a run begins with the run's marker again: one run
            self.drop_runs += not self.in_drop_run
            self.lost_with_writer += lost_with_writer
            if why and len(self.writer_failures) < 10:
                self.writer_failures.append(why)
        else:
            self.drop_resyncs += 1
        self.in_drop_run = begin

    def feed_row(
        self,
        d: Any,
        cap: float,
        rec_cap: float | None,
        diff: dict[str, Any] | None,
        out: float,
        in_drop_run: bool = False,
    ) -> None:
        """`cap`: the logged cap; `rec_cap`: the recomputed one (None: not recomputed);
        `in_drop_run`: the row lies inside a run of records the recorder dropped."""
        self.decisions += 1
        self.decisions_in_drop_runs += in_drop_run
        logged_cap = cap
        if rec_cap is not None:
            cap = min(cap, rec_cap)  # the recomputed cap too
        if not out <= cap + OUTPUT_TOLERANCE_MPS:
            self.violations += 1
            over_logged = not out <= logged_cap + OUTPUT_TOLERANCE_MPS
            self.over_logged_cap += over_logged
            self.violations_in_drop_runs += in_drop_run and not over_logged
            self.by_drone.setdefault(d.drone_id, [0, 0])[0] += 1
            if len(self.examples) < 10:
                self.examples.append(
                    {
                        "stamp_ns": d.stamp_ns,
                        "drone_id": d.drone_id,
                        "output_mps": out,
                        "cap_mps": cap,
                        "logged_cap_mps": d.cap_mps,
                    }
                )
        if diff is None:
            return
        if diff:
            self.mismatched += 1
            self.different_in_drop_runs += in_drop_run
            self.by_drone.setdefault(d.drone_id, [0, 0])[1] += 1
            if len(self.mismatch_examples) < 10:
                self.mismatch_examples.append(
                    {
                        "stamp_ns": d.stamp_ns,
                        "drone_id": d.drone_id,
                        "fields": {k: [repr(a), repr(b)] for k, (a, b) in diff.items()},
                    }
                )
        else:
            self.reproduced += 1

    def count_clean(self, n: int, in_drop_run: int = 0) -> None:
        """`n` rows within their cap and reproduced exactly, `in_drop_run` of them inside a
        run of drops: what `feed_row` would count."""
        self.decisions += n
        self.reproduced += n
        self.decisions_in_drop_runs += in_drop_run

    def result(self) -> dict[str, Any]:
        ok = self.decisions - self.violations
        return {
            "decisions": self.decisions,
            "within_cap": ok,
            "violations": self.violations,
            "over_logged_cap": self.over_logged_cap,
            "percent": 100.0 * ok / self.decisions if self.decisions else 0.0,
            "examples": self.examples,
            "recomputed_identical": self.reproduced,
            "recomputed_different": self.mismatched,
            "mismatch_examples": self.mismatch_examples,
            "drop_runs": {
                "marked": self.marks_drops,
                "runs": self.drop_runs,
                "resyncs": self.drop_resyncs,
                "decisions_inside": self.decisions_in_drop_runs,
                "violations_inside": self.violations_in_drop_runs,
                "recomputed_different_inside": self.different_in_drop_runs,
                "lost_with_writer": self.lost_with_writer,
                "writer_failures": self.writer_failures,
            },
            "by_drone": {
                d: {"violations": v, "recomputed_different": m}
                for d, (v, m) in sorted(self.by_drone.items())
            },
        }


@dataclass
class _Window:
    """Caps decided over the last response time: their maximum, by a monotonic deque."""

    caps: deque[tuple[int, float]] = field(default_factory=deque)

    def push(self, t_ns: int, cap: float) -> None:
        while self.caps and self.caps[-1][1] <= cap:
            self.caps.pop()
        self.caps.append((t_ns, cap))

    def max_since(self, t0_ns: int) -> float | None:
        # keep the newest cap older than t0 too: it was still in force at t0
        while len(self.caps) > 1 and self.caps[1][0] <= t0_ns:
            self.caps.popleft()
        return self.caps[0][1] if self.caps else None


@dataclass
class StateCompliance:
    """A pose at time t complies when its speed is within the largest cap decided in
    [t - response time, t]: a cap that just dropped leaves the drone that long to slow down."""

    response_time_ns: dict[str, int]
    tolerance_mps: float = 0.05
    samples: int = 0
    within: int = 0
    worst_excess_mps: float = 0.0
    worst: dict[str, Any] | None = None
    _windows: dict[str, _Window] = field(default_factory=dict)

    def on_cap(self, drone_id: str, t_ns: int, cap_mps: float) -> None:
        w = self._windows.get(drone_id)
        if w is None:
            w = self._windows[drone_id] = _Window()
        w.push(t_ns, cap_mps)

    def settled(self, drone_id: str, t_ns: int, cap_mps: float) -> bool:
        """No larger cap within the response time: the drone has had time to comply."""
        w = self._windows.get(drone_id)
        if w is None:
            return False
        peak = w.max_since(t_ns - self.response_time_ns.get(drone_id, 0))
        return peak is not None and peak <= cap_mps + self.tolerance_mps

    def on_pose(self, drone_id: str, t_ns: int, speed_mps: float) -> None:
        w = self._windows.get(drone_id)
        if w is None:
            return
        cap = w.max_since(t_ns - self.response_time_ns.get(drone_id, 0))
        if cap is None:
            return
        self.samples += 1
        excess = speed_mps - cap
        if excess <= self.tolerance_mps:
            self.within += 1
        elif excess > self.worst_excess_mps:
            self.worst_excess_mps = excess
            self.worst = {
                "drone_id": drone_id,
                "stamp_ns": t_ns,
                "speed_mps": speed_mps,
                "cap_mps": cap,
            }

    def result(self) -> dict[str, Any]:
        return {
            "pose_samples": self.samples,
            "within_cap": self.within,
            "percent": 100.0 * self.within / self.samples if self.samples else 100.0,
            "tolerance_mps": self.tolerance_mps,
            "response_time_s": {k: v / 1e9 for k, v in self.response_time_ns.items()},
            "worst_excess_mps": self.worst_excess_mps,
            "worst": self.worst,
        }
