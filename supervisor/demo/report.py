"""The demo's table: one column per governed run (by separation model), then ungoverned."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from supervisor.demo.metrics import Summary


def _line(name: str, *cells: str) -> str:
    return f"  {name:<46}" + "".join(f" {c:>14}" for c in cells)


def report(
    runs: Sequence[tuple[str, Summary]],
    u: Summary,
    collab_m: float,
    margin_m: float,
    recorded: Sequence[str],
) -> str:
    """The demo's table: one column per governed run (by separation model), then ungoverned."""
    cols = [*runs, ("ungoverned", u)]

    def row(name: str, cell: Callable[[Summary], str]) -> str:
        return _line(name, *(cell(x) for _, x in cols))

    def ratio(g: Summary) -> str:
        if u.crossings_per_min <= 0:
            return "n/a"
        return f"{g.crossings_per_min / u.crossings_per_min:.2f}"

    def force(x: Summary) -> str:
        if x.worst_ratio == 0.0:
            return "none possible"
        return f"{x.worst_force_n:.0f}/{x.worst_force_limit_n:.0f} N"

    lines = [
        "",
        _line("", *(f"{name}" if name == "ungoverned" else f"{name} model" for name, _ in cols)),
        row("crossings per minute", lambda x: f"{x.crossings_per_min:.1f}"),
        row("throughput / ungoverned", ratio),
        row(
            "reachable contact above the force cap, drone-steps",
            lambda x: f"{x.reach_over} of {x.reach_checked}",
        ),
        row(
            "  worst reachable contact speed over the cap, m/s",
            lambda x: f"{x.reach_excess_mps:.2f}",
        ),
        row("  worst reachable contact force / limit", lambda x: f"{x.reach_worst_ratio:.2f}"),
        row("straight at the person: worst force / limit", force),
        row(
            "  (impact speed, body region)",
            lambda x: f"{x.worst_force_speed_mps:.2f} m/s {x.worst_force_region}",
        ),
        row("  worst force as a fraction of the limit", lambda x: f"{x.worst_ratio:.2f}"),
        row(
            f"time inside collaborative radii ({collab_m:.1f} m), drone-s",
            lambda x: f"{x.collab_time_s:.1f}",
        ),
        row(
            f"within reach ({margin_m:g} m): worst force / limit, drone-s",
            lambda x: f"{x.reach_ratio:.2f} ({x.reach_time_s:.1f} s)",
        ),
        row(
            "  straight at: time contact was possible, drone-s",
            lambda x: f"{x.contact_possible_s:.2f}",
        ),
        row("closest approach to a person, m", lambda x: f"{x.min_distance_m:.2f}"),
        "",
        "  throughput governed / ungoverned: "
        + ", ".join(f"{name} model {ratio(g)}" for name, g in runs),
        *(f"  governed ({name} model): {g.force_check.describe()}" for name, g in runs),
        f"  ungoverned: worst force {max(u.worst_ratio, u.reach_ratio):.2f} of the limit",
        *(f"  recorded: {r}" for r in recorded),
    ]
    return "\n".join(lines)
