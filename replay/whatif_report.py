"""The what-if diff report: per drone and for the fleet, what a change would have done.

From every logged decision beside its re-decision under the changed inputs (`replay.whatif`):

- where the cap or the output changed, and by how much (the largest changes listed with their
  time and position, and a count per zone);
- time spent limited below given speeds, before and after;
- the worst predicted contact force per body region, before and after, while the force cap
  binds (supervisor/core/force_limit.py: the audit's definition), and whether any went up;
- a throughput proxy: distance at the commanded speed against distance at the limited speed.

Rendered as terminal text, JSON (`report` itself) or a self-contained HTML page.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from profiles.physics import force_limit_n
from replay.whatif import Row, speed
from supervisor.core.capmodel import CapModel
from supervisor.core.force_limit import predicted_force_n
from supervisor.core.reasons import B_FORCE, Binding

MAX_STEP_S = 0.2  # a decision stands for at most this long (longer is a gap)
FLEET = "(fleet)"


def _policy(model: CapModel, zone_id: str) -> Any:
    if zone_id:
        for v in model.variants[1:]:
            if model.policy.zones[v.zone_index].id == zone_id:
                return v.policy
    return model.policy


@dataclass
class WhatIfReport:
    below_mps: tuple[float, ...] = (0.5, 1.0, 2.0)
    top: int = 10
    rows: int = 0
    not_redecided: int = 0
    _cols: dict[str, list[Any]] = field(default_factory=dict)
    _forces: dict[tuple[Any, ...], tuple[float, float]] = field(default_factory=dict)
    before_policy: str = ""
    after_policy: str = ""

    def _force(
        self, model: CapModel, af: int, k: int, region: str, zone: str, v: float
    ) -> tuple[float, float]:
        key = (id(model), af, k, region, zone, v)
        hit = self._forces.get(key)
        if hit is None:
            policy = _policy(model, zone)
            reg = model.regions.regions[model.regions.index(region)]
            f = predicted_force_n(model, af, k, region, policy, v)
            hit = self._forces[key] = (f, force_limit_n(reg, policy))
        return hit

    def on_row(self, r: Row) -> None:
        self.rows += 1
        if r.batch is None:
            self.not_redecided += 1
            return
        d, b, i = r.logged, r.batch, r.i
        self.before_policy = r.before.policy.id
        self.after_policy = r.after.policy.id
        after_zone = b.zone_ids[int(b.zone_index[i])] if b.zone_index[i] >= 0 else ""
        after_region = b.region_ids[int(b.region_index[i])]
        out_b = speed(d.limited_velocity_mps)
        out_a = float(np.linalg.norm(b.limited_velocity_mps[i]))
        fb = fa = (math.nan, math.nan)
        if d.binding_code == B_FORCE:
            fb = self._force(
                r.before, r.airframe_before, d.model_index, d.body_region, d.zone_id, out_b
            )
        if int(b.binding[i]) == B_FORCE:
            fa = self._force(
                r.after, r.airframe_after, int(b.model_index[i]), after_region, after_zone, out_a
            )
        lv = b.limited_velocity_mps[i]
        v = d.limited_velocity_mps
        values = {
            "drone": d.drone_id,
            "t_ns": int(d.stamp_ns),
            "x": r.position_m[0],
            "y": r.position_m[1],
            "z": r.position_m[2],
            "cap_before": float(d.cap_mps),
            "cap_after": float(b.cap_mps[i]),
            "out_before": out_b,
            "out_after": out_a,
            "out_changed": (v.x, v.y, v.z) != (float(lv[0]), float(lv[1]), float(lv[2])),
            "command": speed(d.command_velocity_mps),
            "binding_before": Binding(d.binding_code).label,
            "binding_after": Binding(int(b.binding[i])).label,
            "region_before": d.body_region,
            "region_after": after_region,
            "zone": after_zone or d.zone_id,
            "force_before": fb[0],
            "limit_before": fb[1],
            "force_after": fa[0],
            "limit_after": fa[1],
        }
        for k, val in values.items():
            self._cols.setdefault(k, []).append(val)

    # ------------------------------------------------------------------ the report

    def report(self) -> dict[str, Any]:
        c = {k: np.array(v) for k, v in self._cols.items()}
        out: dict[str, Any] = {
            "rows": self.rows,
            "not_redecided": self.not_redecided,
            "policy": {"before": self.before_policy, "after": self.after_policy},
            "below_mps": list(self.below_mps),
            "by_drone": {},
        }
        if not self._cols:
            out["fleet"] = {}
            out["largest_changes"] = []
            return out
        n = len(c["drone"])
        step = np.zeros(n)
        for d in np.unique(c["drone"]):
            idx = np.flatnonzero(c["drone"] == d)
            idx = idx[np.argsort(c["t_ns"][idx], kind="stable")]
            dt = np.diff(c["t_ns"][idx]) / 1e9
            last = dt[-1] if len(dt) else 0.0
            step[idx] = np.minimum(np.append(dt, last), MAX_STEP_S)
        c["step"] = step
        out["fleet"] = self._summary(c, np.ones(n, dtype=bool))
        for d in sorted(set(self._cols["drone"])):
            out["by_drone"][d] = self._summary(c, c["drone"] == d)
        delta = np.abs(c["out_after"] - c["out_before"]) + np.abs(c["cap_after"] - c["cap_before"])
        order = np.argsort(-delta, kind="stable")[: self.top]
        out["largest_changes"] = [
            {
                "drone": str(c["drone"][i]),
                "t_ns": int(c["t_ns"][i]),
                "position_m": [round(float(c[a][i]), 3) for a in ("x", "y", "z")],
                "zone": str(c["zone"][i]) or None,
                "cap_mps": [float(c["cap_before"][i]), float(c["cap_after"][i])],
                "output_mps": [float(c["out_before"][i]), float(c["out_after"][i])],
                "binding": [str(c["binding_before"][i]), str(c["binding_after"][i])],
            }
            for i in order.tolist()
            if delta[i] > 0
        ]
        return out

    def _summary(self, c: dict[str, Any], sel: Any) -> dict[str, Any]:
        cap_b, cap_a = c["cap_before"][sel], c["cap_after"][sel]
        out_b, out_a = c["out_before"][sel], c["out_after"][sel]
        step, cmd = c["step"][sel], c["command"][sel]
        cap_changed = cap_b != cap_a
        out_changed = c["out_changed"][sel]
        d_cap = cap_a - cap_b
        zones: dict[str, int] = {}
        for z in c["zone"][sel][cap_changed | out_changed].tolist():
            zones[z or "(no zone)"] = zones.get(z or "(no zone)", 0) + 1
        forces: dict[str, dict[str, Any]] = {}
        for side in ("before", "after"):
            f, lim = c[f"force_{side}"][sel], c[f"limit_{side}"][sel]
            regions = c[f"region_{side}"][sel]
            for region in np.unique(regions[~np.isnan(f)]).tolist():
                m = (regions == region) & ~np.isnan(f)
                k = int(np.argmax(f[m]))
                e = forces.setdefault(region, {"before": None, "after": None})
                e[side] = {
                    "force_n": float(f[m][k]),
                    "limit_n": float(lim[m][k]),
                    "decisions": int(m.sum()),
                }
        for e in forces.values():
            b, a = e["before"], e["after"]
            e["went_up"] = a is not None and (b is None or a["force_n"] > b["force_n"] * (1 + 1e-9))
        commanded = float(np.sum(cmd * step))
        return {
            "decisions": len(cap_b),
            "cap_changed": int(cap_changed.sum()),
            "output_changed": int(out_changed.sum()),
            "cap_delta_mps": {
                "min": float(d_cap.min()),
                "max": float(d_cap.max()),
                "mean": float(d_cap.mean()),
            },
            "changed_by_zone": zones,
            "time_below_s": {
                f"{v:g}": {
                    "before": float(np.sum(step[cap_b < v])),
                    "after": float(np.sum(step[cap_a < v])),
                }
                for v in self.below_mps
            },
            "contact_force_by_region": forces,
            "force_went_up": sorted(r for r, e in forces.items() if e["went_up"]),
            "distance_m": {
                "commanded": commanded,
                "before": float(np.sum(np.minimum(out_b, cmd) * step)),
                "after": float(np.sum(np.minimum(out_a, cmd) * step)),
            },
            "cap_higher_anywhere": bool(np.any(cap_a > cap_b)),
        }


# --------------------------------------------------------------------------- rendering


def _ratio(dist: dict[str, float], side: str) -> str:
    return f"{dist[side] / dist['commanded']:.3f}" if dist["commanded"] > 0 else "-"


def text_lines(rep: dict[str, Any], start_ns: int = 0) -> list[str]:
    lines = [
        f"what-if: policy {rep['policy']['before']} -> {rep['policy']['after']}, "
        f"{rep['rows']} logged decisions re-decided"
        + (f" ({rep['not_redecided']} could not be)" if rep["not_redecided"] else "")
    ]
    if not rep["fleet"]:
        return [*lines, "no decision re-decided"]
    head = f"{'drone':<12} {'cap chg':>8} {'out chg':>8} {'dcap min/max m/s':>18}"
    below = "".join(f" {'<' + k + ' s b/a':>16}" for k in rep["fleet"]["time_below_s"])
    lines.append(head + below + f" {'throughput b/a':>15}")
    for name, s in [*rep["by_drone"].items(), (FLEET, rep["fleet"])]:
        dc = s["cap_delta_mps"]
        row = (
            f"{name:<12} {s['cap_changed']:>8} {s['output_changed']:>8} "
            f"{dc['min']:>+8.2f}/{dc['max']:<+8.2f}"
        )
        for t in s["time_below_s"].values():
            row += f" {t['before']:>7.1f}/{t['after']:<7.1f}"
        d = s["distance_m"]
        row += f" {_ratio(d, 'before'):>7}/{_ratio(d, 'after'):<7}"
        lines.append(row.rstrip())
    f = rep["fleet"]
    lines.append("worst predicted contact force while the force cap binds, by region:")
    for region, e in sorted(f["contact_force_by_region"].items()):

        def one(x: dict[str, Any] | None) -> str:
            return "-" if x is None else f"{x['force_n']:.1f} N (limit {x['limit_n']:.1f})"

        up = "  WENT UP" if e["went_up"] else ""
        lines.append(f"  {region:<18} before {one(e['before'])}, after {one(e['after'])}{up}")
    if f["changed_by_zone"]:
        zones = ", ".join(f"{z} {n}" for z, n in sorted(f["changed_by_zone"].items()))
        lines.append(f"changed decisions by zone: {zones}")
    if rep["largest_changes"]:
        lines.append("largest changes:")
        for ch in rep["largest_changes"]:
            t = (ch["t_ns"] - start_ns) / 1e9
            x, y, z = ch["position_m"]
            lines.append(
                f"  {ch['drone']} t={t:.2f} s at ({x:.1f}, {y:.1f}, {z:.1f}): cap "
                f"{ch['cap_mps'][0]:.2f} -> {ch['cap_mps'][1]:.2f} m/s, output "
                f"{ch['output_mps'][0]:.2f} -> {ch['output_mps'][1]:.2f} m/s, "
                f"{ch['binding'][0]} -> {ch['binding'][1]}"
            )
    return lines


def html_page(rep: dict[str, Any], title: str, start_ns: int = 0) -> str:
    """A self-contained page: the fleet and per-drone tables, forces, largest changes."""
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{e(title)}</title><style>body{{font-family:sans-serif;margin:2em}}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:.2em .6em;text-align:right}th{background:#eee}.up{color:#b00;"
        "font-weight:bold}</style></head><body>",
        f"<h1>{e(title)}</h1>",
        f"<p>policy {e(rep['policy']['before'])} &rarr; {e(rep['policy']['after'])}; "
        f"{rep['rows']} logged decisions re-decided</p>",
    ]
    if rep["fleet"]:
        keys = list(rep["fleet"]["time_below_s"])
        parts.append(
            "<h2>Per drone and fleet</h2><table><tr><th>drone</th><th>decisions</th>"
            "<th>cap changed</th><th>output changed</th><th>&Delta;cap min</th>"
            "<th>&Delta;cap max</th>"
            + "".join(f"<th>s below {e(k)} m/s before / after</th>" for k in keys)
            + "<th>throughput before / after</th></tr>"
        )
        for name, s in [*rep["by_drone"].items(), (FLEET, rep["fleet"])]:
            dc, d = s["cap_delta_mps"], s["distance_m"]
            cells = [
                e(name),
                s["decisions"],
                s["cap_changed"],
                s["output_changed"],
                f"{dc['min']:+.3f}",
                f"{dc['max']:+.3f}",
            ]
            cells += [f"{t['before']:.1f} / {t['after']:.1f}" for t in s["time_below_s"].values()]
            cells.append(f"{_ratio(d, 'before')} / {_ratio(d, 'after')}")
            parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append(
            "</table><h2>Worst predicted contact force (force cap binding)</h2>"
            "<table><tr><th>region</th><th>before N</th><th>after N</th>"
            "<th>limit N</th><th></th></tr>"
        )
        for region, f in sorted(rep["fleet"]["contact_force_by_region"].items()):
            b, a = f["before"], f["after"]
            lim = (a or b)["limit_n"]
            up = "<td class='up'>went up</td>" if f["went_up"] else "<td></td>"
            fb = "-" if b is None else f"{b['force_n']:.1f}"
            fa = "-" if a is None else f"{a['force_n']:.1f}"
            parts.append(
                f"<tr><td>{e(region)}</td><td>{fb}</td><td>{fa}</td><td>{lim:.1f}</td>{up}</tr>"
            )
        parts.append(
            "</table><h2>Largest changes</h2><table><tr><th>drone</th><th>t s</th>"
            "<th>x, y, z m</th><th>zone</th><th>cap m/s</th><th>output m/s</th>"
            "<th>binding</th></tr>"
        )
        for ch in rep["largest_changes"]:
            t = (ch["t_ns"] - start_ns) / 1e9
            pos = ", ".join(f"{v:.1f}" for v in ch["position_m"])
            parts.append(
                f"<tr><td>{e(ch['drone'])}</td><td>{t:.2f}</td><td>{pos}</td>"
                f"<td>{e(ch['zone'] or '')}</td>"
                f"<td>{ch['cap_mps'][0]:.2f} &rarr; {ch['cap_mps'][1]:.2f}</td>"
                f"<td>{ch['output_mps'][0]:.2f} &rarr; {ch['output_mps'][1]:.2f}</td>"
                f"<td>{e(ch['binding'][0])} &rarr; {e(ch['binding'][1])}</td></tr>"
            )
        parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)
