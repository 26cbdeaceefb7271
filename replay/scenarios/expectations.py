"""The expectations' checks: each turns a `DecisionSeries` into an `Outcome`.

An outcome holds the measured value, the threshold it is held to, the verdict and, when it
fails, where: which drone, at what time, value against threshold, as an assertion message
(`Outcome.message`). A check that finds nothing to judge (no stale pose, no row in the zone,
no force-bound decision) fails with that reason where the expectation asks for at least one
episode or row: an expectation never passes for want of evidence.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from profiles.physics import force_limit_n
from replay.scenarios import model as m
from replay.scenarios.series import DecisionSeries
from supervisor.core.force_limit import predicted_force_n, within_limit
from supervisor.core.geometry import points_in_polygon
from supervisor.core.reasons import B_FORCE
from supervisor.core.state import NEVER

_SLACK = 1e-9


@dataclass(frozen=True)
class Outcome:
    check: str  # the kind
    name: str  # the expectation's name (the kind when unnamed)
    value: str
    threshold: str
    passed: bool
    detail: str = ""  # where it failed, or what it measured

    @property
    def message(self) -> str:
        word = "passed" if self.passed else "FAILED"
        head = f"{self.name}: {word}: {self.value} against {self.threshold}"
        return f"{head}; {self.detail}" if self.detail else head


@dataclass(frozen=True)
class Context:
    """What some checks need besides the series: where relative paths start, the run's logs."""

    base: Path
    logs: tuple[Path, ...] = ()


def make_outcome(e: Any, value: str, threshold: str, passed: bool, detail: str = "") -> Outcome:
    return Outcome(e.check, e.name or e.check, value, threshold, passed, detail)


# --------------------------------------------------------------------------- checks


def force_limit(s: DecisionSeries, e: m.ForceLimit) -> Outcome:
    rows = np.flatnonzero(s.binding == B_FORCE)
    worst: dict[str, tuple[float, int]] = {}  # region -> (force / limit, row)
    cache: dict[tuple[Any, ...], float] = {}
    for i in rows.tolist():
        region = s.region(i)
        if e.regions and region not in e.regions:
            continue
        policy = _zone_policy(s, s.zone(i))
        af, k, v = int(s.airframe[i]), int(s.model_index[i]), float(s.limited_mps[i])
        key = (af, k, region, s.zone(i), v)
        ratio = cache.get(key)
        if ratio is None:
            reg = s.model.regions.regions[s.model.regions.index(region)]
            force = predicted_force_n(s.model, af, k, region, policy, v)
            ratio = cache[key] = force / force_limit_n(reg, policy)
        if region not in worst or ratio > worst[region][0]:
            worst[region] = (ratio, i)
    if not worst:
        return make_outcome(
            e,
            "no force-bound decision",
            f"<= {e.max_fraction:g} of the limit",
            False,
            "the contact-force cap never bound: nothing was judged",
        )
    region, (ratio, i) = max(worst.items(), key=lambda kv: kv[1][0])
    ok = all(within_limit(r, e.max_fraction) for r, _ in worst.values())
    per = ", ".join(f"{r} {w[0]:.3f}" for r, w in sorted(worst.items()))
    detail = f"worst {region} {ratio:.3f} of its limit, {s.row_text(i)} ({per})"
    return make_outcome(e, f"{ratio:.3f} of the limit", f"<= {e.max_fraction:g}", ok, detail)


def _zone_policy(s: DecisionSeries, zone_id: str) -> Any:
    if zone_id:
        for v in s.model.variants[1:]:
            if s.model.policy.zones[v.zone_index].id == zone_id:
                return v.policy
    return s.model.policy


def cap_respected(s: DecisionSeries, e: m.CapRespected) -> Outcome:
    if not len(s):
        return make_outcome(e, "no decision", "|output| <= cap", False, "the run decided nothing")
    over = s.limited_mps - s.cap_mps * (1 + _SLACK)
    i = int(np.argmax(over))
    n_over = int(np.count_nonzero(over > 0))
    if n_over:
        detail = (
            f"{n_over} of {len(s)} outputs above their cap; worst {s.row_text(i)}: "
            f"{s.limited_mps[i]:.4f} m/s > cap {s.cap_mps[i]:.4f} m/s ({s.reason(i)})"
        )
        return make_outcome(e, f"{n_over} above cap", "0", False, detail)
    return make_outcome(e, "0 above cap", "0", True, f"{len(s)} outputs within their cap")


def hover_after_stale_pose(s: DecisionSeries, e: m.HoverAfterStalePose) -> Outcome:
    tick_ns = round(1e9 / s.watchdog_hz)
    allowed_ns = e.within_ticks * tick_ns
    timeout = s.timeouts.pose_ns
    episodes = 0
    worst: tuple[int, int] | None = None  # (delay ns, row)
    for d in range(len(s.drone_ids)):
        idx = np.flatnonzero(s.drone == d)
        if not len(idx):
            continue
        t, stamp, hover = s.t_ns[idx], s.pose_stamp_ns[idx], s.hover[idx]
        stale = (t - stamp > timeout) & (stamp > NEVER)
        k = 0
        while k < len(idx):
            if not stale[k]:
                k += 1
                continue
            # an episode: rows since the pose's age passed the timeout, same pose stamp
            j = k
            while j < len(idx) and stale[j] and stamp[j] == stamp[k]:
                j += 1
            episodes += 1
            stale_at = int(stamp[k]) + timeout
            first = next((r for r in range(k, j) if hover[r]), None)
            if first is None:
                delay, row = int(t[j - 1]) - stale_at + tick_ns, int(idx[j - 1])
            else:
                delay, row = int(t[first]) - stale_at, int(idx[first])
            if worst is None or delay > worst[0]:
                worst = (delay, row)
            k = j
    threshold = (
        f"<= {allowed_ns / 1e6:g} ms ({e.within_ticks} watchdog tick(s) at {s.watchdog_hz:g} Hz)"
    )
    if episodes < e.min_episodes or worst is None:
        return make_outcome(
            e,
            f"{episodes} stale-pose episodes",
            threshold,
            False,
            f"expected at least {e.min_episodes} stale-pose episode(s)",
        )
    delay, row = worst
    ok = delay <= allowed_ns
    detail = (
        f"worst of {episodes} episodes: {s.row_text(row)}, hover {delay / 1e6:.1f} ms after the "
        f"pose went stale ({s.reason(row)})"
    )
    return make_outcome(e, f"{delay / 1e6:.1f} ms", threshold, ok, detail)


def force_cap_after_source_silent(s: DecisionSeries, e: m.ForceCapAfterSourceSilent) -> Outcome:
    src = next((x for x in s.sources if x.id == e.source), None)
    if src is None or e.source not in s.source_fresh_ns:
        known = [x.id for x in s.sources]
        return make_outcome(e, "no such source", "-", False, f"source {e.source!r} not in {known}")
    tick_ns = round(1e9 / s.watchdog_hz)
    allowed_ns = round(e.within_s * 1e9) if e.within_s is not None else src.timeout_ns + tick_ns
    fresh = s.source_fresh_ns[e.source]
    inst = s.instant_ns
    silent = (inst - fresh) > src.timeout_ns
    # the instants of each silence, by the fresh stamp it began from
    cov = None if src.coverage_xy_m is None else np.array(src.coverage_xy_m)
    row_inst = np.searchsorted(inst, s.t_ns)
    episodes = 0
    worst: tuple[int, int, str] | None = None
    named = s.source_names.index(e.source) if e.source in s.source_names else -2
    stale_named = s.stale_index == named
    capped = (stale_named & (s.cap_mps <= s.force_cap_mps * (1 + _SLACK))) | s.hover
    inside = (
        np.ones(len(s), dtype=bool)
        if cov is None
        else points_in_polygon(s.position_m[:, :2], cov)
        if len(s)
        else np.zeros(0, dtype=bool)
    )
    k = 0
    while k < len(inst):
        if not silent[k] or fresh[k] == NEVER:
            k += 1
            continue
        j = k
        while j < len(inst) and silent[j]:  # late frames do not end a silence
            j += 1
        episodes += 1
        t0 = int(fresh[k])  # the freshest frame's stamp: silent since
        rows = np.flatnonzero((row_inst >= k) & (row_inst < j) & inside)
        for d in np.unique(s.drone[rows]).tolist():
            mine = rows[s.drone[rows] == d]
            held = capped[mine]
            if not held.any():
                delay, row, why = int(s.t_ns[mine[-1]]) - t0 + tick_ns, int(mine[-1]), "never held"
            else:
                first = int(np.argmax(held))
                if held[first:].all():
                    delay, row, why = int(s.t_ns[mine[first]]) - t0, int(mine[first]), "held"
                else:  # released before the source came back
                    gone = int(mine[first + int(np.argmin(held[first:]))])
                    delay, row, why = int(s.t_ns[gone]) - t0, gone, "released"
            if worst is None or delay > worst[0]:
                worst = (delay, row, why)
        k = j
    threshold = f"<= {allowed_ns / 1e9:g} s after its last fresh frame"
    if episodes < e.min_episodes or worst is None:
        return make_outcome(
            e,
            f"{episodes} silences of {e.source}",
            threshold,
            False,
            f"expected at least {e.min_episodes} silence(s) of {e.source}"
            + (" with a drone inside its coverage" if episodes else ""),
        )
    delay, row, why = worst
    ok = delay <= allowed_ns and why == "held"
    detail = (
        f"worst of {episodes} silence(s): {s.row_text(row)}, force cap {why} "
        f"{delay / 1e9:.3f} s after {e.source}'s last fresh frame ({s.reason(row)})"
    )
    return make_outcome(e, f"{delay / 1e9:.3f} s", threshold, ok, detail)


def zone_speed(s: DecisionSeries, e: m.ZoneSpeed) -> Outcome:
    zones = {z.id: z for z in s.model.policy.zones}
    zone = zones.get(e.zone)
    if zone is None:
        return make_outcome(
            e,
            "no such zone",
            f"<= {e.max_mps:g} m/s",
            False,
            f"zone {e.zone!r} not in the policy's zones {sorted(zones)}",
        )
    if not len(s):
        return make_outcome(
            e, "no decision", f"<= {e.max_mps:g} m/s", False, "the run decided nothing"
        )
    poly = np.array(zone.polygon_xy_m)
    z = s.position_m[:, 2]
    inside = (
        points_in_polygon(s.position_m[:, :2], poly)
        & (z >= zone.z_range_m[0])
        & (z <= zone.z_range_m[1])
    )
    rows = np.flatnonzero(inside)
    threshold = f"<= {e.max_mps:g} m/s"
    if len(rows) < e.min_rows:
        return make_outcome(
            e,
            f"{len(rows)} rows in {e.zone}",
            threshold,
            False,
            f"expected at least {e.min_rows} decision(s) inside {e.zone}",
        )
    if not len(rows):
        return make_outcome(e, "no row in zone", threshold, True, "min_rows = 0")
    i = int(rows[np.argmax(s.limited_mps[rows])])
    v = float(s.limited_mps[i])
    ok = v <= e.max_mps * (1 + _SLACK)
    detail = f"fastest of {len(rows)} rows in {e.zone}: {s.row_text(i)} ({s.reason(i)})"
    return make_outcome(e, f"{v:.3f} m/s", threshold, ok, detail)


def throughput_ratio(s: DecisionSeries, e: m.ThroughputRatio) -> Outcome:
    step = s.step_s()
    commanded = float(np.sum(s.command_mps * step))
    limited = float(np.sum(np.minimum(s.limited_mps, s.command_mps) * step))
    if commanded <= 0.0:
        return make_outcome(
            e,
            "nothing commanded",
            f">= {e.min_ratio:g}",
            False,
            "no distance was commanded: no throughput to compare",
        )
    ratio = limited / commanded
    ok = ratio >= e.min_ratio * (1 - _SLACK)
    detail = f"{limited:.1f} m at the limited speed of {commanded:.1f} m commanded"
    return make_outcome(e, f"{ratio:.3f}", f">= {e.min_ratio:g}", ok, detail)


def audit_verdict(s: DecisionSeries, e: m.AuditVerdict, ctx: Context) -> Outcome:
    from replay.audit.run import audit_logs

    allowed = " or ".join(e.verdicts)
    if not ctx.logs:
        return make_outcome(e, "no log", allowed, False, "the run wrote no log to audit")
    result = audit_logs(list(ctx.logs))
    ok = result.verdict in e.verdicts
    why = "; ".join(result.reasons[:3]) or "no reason given"
    return make_outcome(e, result.verdict, allowed, ok, why)


def evaluate(s: DecisionSeries, e: Any, ctx: Context) -> Outcome:
    if isinstance(e, m.IdenticalToGolden):
        from replay.scenarios.golden import identical_to_golden

        return identical_to_golden(s, e, ctx)
    if isinstance(e, m.AuditVerdict):
        return audit_verdict(s, e, ctx)
    check = {
        "force_limit": force_limit,
        "cap_respected": cap_respected,
        "hover_after_stale_pose": hover_after_stale_pose,
        "force_cap_after_source_silent": force_cap_after_source_silent,
        "zone_speed": zone_speed,
        "throughput_ratio": throughput_ratio,
    }[e.check]
    return check(s, e)  # type: ignore[operator]
