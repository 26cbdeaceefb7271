"""The audit's self-contained HTML report: tables and inline SVG plots (replay/audit/plots.py),
no scripts, no network."""

from __future__ import annotations

import json
from collections import Counter
from html import escape
from typing import Any

from replay.audit.plots import distance_plot, speed_plot, trajectory_plot
from replay.audit.run import AuditResult
from replay.audit.series import DroneSeries
from replay.audit.text import drop_runs_line
from supervisor.core.separation import separation_distance_m

MAX_DRONE_PLOTS = 8
_CSS = """
body{font-family:sans-serif;margin:24px;color:#222;max-width:1100px}
h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
td,th{border:1px solid #ddd;padding:3px 8px;text-align:left}th{background:#f4f4f4}
.PASS{background:#2e7d32}.WARN{background:#ef6c00}.FAIL{background:#c62828}
.verdict{color:#fff;padding:10px 16px;font-size:20px;display:inline-block;border-radius:4px}
.ok{color:#2e7d32}.bad{color:#c62828;font-weight:bold}code{font-size:12px}
"""


def _t0(result: AuditResult) -> int:
    firsts = [s.first_ns for s in result.series.drones.values() if s.first_ns is not None]
    return min(firsts) if firsts else 0


def _ranked(result: AuditResult) -> list[tuple[str, DroneSeries]]:
    """The drones, those an auditor should look at first, first."""
    rep = result.report
    cmd = rep["command_compliance"].get("by_drone", {})
    eps = rep["stale_inputs"]["episodes"]
    unhandled = Counter(e["drone_id"] for e in eps if not e["handled_conservatively"])
    episodes = Counter(e["drone_id"] for e in eps)

    def key(item: tuple[str, DroneSeries]) -> tuple[float, ...]:
        d, s = item
        c = cmd.get(d, {})
        found = c.get("violations", 0) + c.get("recomputed_different", 0)
        return (-found, -unhandled[d], -episodes[d], s.closest_m())

    drones = list(result.series.drones.items())
    if len(drones) <= MAX_DRONE_PLOTS:
        return drones  # all of them, in log order
    return sorted(drones, key=key)  # stable: log order among equals


def _table(head: list[str], rows: list[list[Any]]) -> str:
    h = "".join(f"<th>{escape(c)}</th>" for c in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><tr>{h}</tr>{body}</table>"


def _stops_table(sp: dict[str, Any], t0: int) -> str:
    """Each stop: scope, who, when, the drones in scope, the time until all obeyed."""
    against = Counter(m["stop_id"] for m in sp["moved_against"])
    rows = []
    for x in sp["stops"]:
        full = x["time_to_full_obedience_s"]
        rows.append([
            x["stop_id"], f"{x['action']} {x['scope']}", x["operator_id"], x["reason"],
            f"{(x['start_ns'] - t0) / 1e9:.2f}",
            "-" if x["released_ns"] is None else f"{(x['released_ns'] - t0) / 1e9:.2f}",
            len(x["drones_in_scope"]), "NOT all" if full is None else f"{full:.2f}",
            ", ".join(x.get("late", [])) or "-", against[x["stop_id"]],
        ])  # fmt: skip
    head = ["stop", "scope", "operator", "reason", "at (s)", "released (s)", "drones",
            "all obeyed after (s)", "late", "moved against"]  # fmt: skip
    return _table(head, rows)


def render(result: AuditResult) -> str:
    rep = result.report
    core = result.core
    v_max, radius_m = 1.0, 0.0
    if core is not None:
        m, pol = core.model, core.model.policy
        v_max = float(max(m.max_speed_mps))
        radius_m = float(
            separation_distance_m(
                v_max,
                pol.response_latency_s,
                float(min(m.max_decel_mps2)),
                pol.margin_m,
                pol.human_speed_mps,
            )
        )
    t0 = _t0(result)
    out = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>fleetsafe audit</title>"
        f"<style>{_CSS}</style></head><body>",
        "<h1>fleetsafe compliance audit</h1>",
        f"<div class='verdict {rep['verdict']}'>{rep['verdict']}</div>",
    ]
    out.append("<ul>" + "".join(f"<li>{escape(r)}</li>" for r in rep["reasons"]) + "</ul>")
    out.append("<h2>Logs</h2>")
    out.append(
        _table(
            ["file", "state", "messages", "recovered bytes"],
            [
                [
                    f["file"],
                    "complete" if f["complete"] else f"cut: {f['error']}",
                    f["messages"],
                    f"{f['recovered_bytes']}/{f['size_bytes']}",
                ]
                for f in rep["files"]
            ]
            + [[r["file"], f"refused: {r['reason']}", 0, "-"] for r in rep["evidence"]["refused"]],
        )
    )
    s = rep.get("session")
    if s:
        out.append(
            f"<p>session <code>{escape(s['session_id'])}</code>, supervisor "
            f"{escape(s['supervisor_id'])} v{escape(s['supervisor_version'])}, policy "
            f"<b>{escape(str(s['policy']))}</b>, {len(s['drones'])} drones</p>"
        )
        out.append(
            _table(["file in force", "sha256"], [[a["name"], a["sha256"]] for a in s["artifacts"]])
        )
    c = rep["command_compliance"]
    cls = "ok" if c["violations"] == 0 else "bad"
    out.append("<h2>Command compliance</h2>")
    out.append(
        f"<p class='{cls}'>{c['within_cap']} of {c['decisions']} outputs within their cap "
        f"({c['percent']:.3f} %). Recomputed from the logged inputs and profiles: "
        f"{c['recomputed_identical']} identical, {c['recomputed_different']} different."
        "</p>"
    )
    if (line := drop_runs_line(rep)) is not None:
        out.append(f"<p>{escape(line[0].upper() + line[1:])}.</p>")
    if c["examples"]:
        out.append(
            _table(
                ["stamp_ns", "drone", "output m/s", "cap m/s"],
                [
                    [e["stamp_ns"], e["drone_id"], f"{e['output_mps']:.3f}", f"{e['cap_mps']:.3f}"]
                    for e in c["examples"]
                ],
            )
        )
    st = rep["state_compliance"]
    if st:
        out.append("<h2>State compliance</h2>")
        out.append(
            f"<p>{st['within_cap']} of {st['pose_samples']} pose samples within the cap "
            f"(+{st['tolerance_mps']} m/s) once the response time had passed "
            f"({st['percent']:.2f} %); worst excess {st['worst_excess_mps']:.3f} m/s.</p>"
        )
    out.append("<h2>Speed against cap</h2>")
    drones = _ranked(result)[:MAX_DRONE_PLOTS]
    out += [speed_plot(d, sr, t0, v_max) for d, sr in drones]
    out.append("<h2>Distance to the nearest person, coloured by speed</h2>")
    out += [distance_plot(d, sr, t0, v_max, radius_m) for d, sr in drones]
    if len(result.series.drones) > MAX_DRONE_PLOTS:
        out.append(
            f"<p>plots show {MAX_DRONE_PLOTS} of {len(result.series.drones)} drones, those with "
            "the most findings first: outputs over their cap and decisions not reproduced, "
            "then stale-input episodes not handled, then any, then the closest approach</p>"
        )
    out.append("<h2>Trajectories, coloured by speed</h2>")
    out.append(f"<p>dashed circles: collaborative-space radius S(v_max) = {radius_m:.1f} m</p>")
    out.append(trajectory_plot(result, v_max, radius_m))
    g = rep["gaps"]
    out.append(f"<h2>Gaps in the record ({g.get('count', 0)})</h2>")
    out.append(
        _table(
            ["stream", "from (s)", "silent for (s)"],
            [
                [x["stream"], f"{(x['start_ns'] - t0) / 1e9:.2f}", f"{x['duration_s']:.2f}"]
                for x in g.get("gaps", [])
            ],
        )
    )
    e = rep["stale_inputs"]
    out.append(f"<h2>Stale-input episodes ({e['count']})</h2>")
    out.append(
        _table(
            ["drone", "kind", "from (s)", "duration (s)", "decisions", "handled"],
            [
                [
                    x["drone_id"],
                    x["kind"],
                    f"{(x['start_ns'] - t0) / 1e9:.2f}",
                    f"{x['duration_s']:.2f}",
                    x["decisions"],
                    "conservatively" if x["handled_conservatively"] else "NOT",
                ]
                for x in e["episodes"]
            ],
        )
    )
    rf = rep["refused_inputs"]
    out.append(f"<h2>Refused inputs ({rf['count']})</h2>")
    out.append(
        _table(
            ["count", "kind", "field", "drone or source", "from (s)", "to (s)", "example reason"],
            [
                [
                    grp["count"],
                    grp["kind"],
                    grp["field"],
                    grp["who"],
                    f"{(grp['first_ns'] - t0) / 1e9:.2f}",
                    f"{(grp['last_ns'] - t0) / 1e9:.2f}",
                    grp["example"],
                ]
                for grp in rf["groups"]
            ],
        )
    )
    x = rep["exposure"]
    if x:
        out.append("<h2>Exposure</h2>")
        rows = [
            [d, f"{v:.1f}", f"{x['force_cap_binding_s'].get(d, 0.0):.1f}"]
            for d, v in sorted(x["collaborative_space_s"].items())
        ]
        out.append(_table(["drone", "in collaborative space (s)", "force cap binding (s)"], rows))
        out.append(
            _table(
                ["drone/zone", "time (s)"],
                [[k, f"{v:.1f}"] for k, v in sorted(x["policy_zone_s"].items())],
            )
        )
        out.append(
            _table(
                [
                    "body region",
                    "worst force at output speed (N)",
                    "output speed (m/s)",
                    "limit (N)",
                    "within",
                    "worst force at measured speed (N)",
                ],
                [
                    [
                        rid,
                        f"{r['output_force_n']:.1f}",
                        f"{r.get('output_speed_mps', 0.0):.2f}",
                        f"{r['limit_n']:.1f}",
                        "yes" if r["within_limit"] else "NO",
                        f"{r['measured_force_n']:.1f}",
                    ]
                    for rid, r in sorted(x["contact_force_by_region"].items())
                ],
            )
        )
    sp = rep.get("stops") or {}
    if sp.get("count"):
        out.append(f"<h2>Operator stops ({sp['count']})</h2>")
        out.append(_stops_table(sp, t0))
    h = rep["hash_chain"]
    broken = any(f["broken_at_record"] is not None for f in h["files"])
    state = "no file" if not h["files"] else "BROKEN" if broken else "verified"
    out.append(f"<h2>Hash chain: {state}</h2>")
    out.append(
        _table(
            [
                "file",
                "records",
                "verified",
                "checkpoints",
                "signed",
                "closed",
                "dropped",
                "problems",
            ],
            [
                [
                    f["file"],
                    f["records"],
                    f["verified_records"],
                    f["checkpoints"],
                    f["signature"],
                    "yes" if f["closed_cleanly"] else "no",
                    f["dropped_by_recorder"],
                    "; ".join((f["problems"] + f["signature_problems"])[:3]),
                ]
                for f in h["files"]
            ],
        )
    )
    out.append(
        "<h2>Verdict (JSON)</h2><pre style='font-size:11px;white-space:pre-wrap'>"
        + escape(json.dumps({"verdict": rep["verdict"], "reasons": rep["reasons"]}, indent=1))
        + "</pre>"
    )
    out.append("</body></html>")
    return "\n".join(out)
