"""The audit's verdict from its report.

FAIL: any output above its cap; a broken hash chain; a record that does not decode with the
log's own schemas; a logged decision that the logged inputs and profiles do not reproduce; a
stale-input episode not answered conservatively; a predicted contact force above its region's
limit at the output speed; a log that cannot be rebuilt.
WARN: a truncated file, gaps, records dropped by the recorder, state compliance below 100 %,
a measured speed whose predicted force exceeds the limit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def verdict(rep: dict[str, Any]) -> tuple[str, list[str]]:
    """PASS, WARN or FAIL, and every reason for it (the FAILs first)."""
    fail: list[str] = []
    warn: list[str] = []
    cmd = rep["command_compliance"]
    dropped = sum(f["dropped_by_recorder"] for f in rep["hash_chain"]["files"])
    if cmd["decisions"] == 0:
        fail.append("no decisions in the log")
    if cmd["violations"]:
        fail.append(f"command compliance {cmd['percent']:.4f} %: {cmd['violations']} over cap")
    if cmd["recomputed_different"]:
        msg = f"{cmd['recomputed_different']} decisions not reproduced from the logged inputs"
        (warn if dropped else fail).append(msg)
    if not rep["hash_chain"]["ok"]:
        fail.append("hash chain broken: records removed, reordered or edited")
    fail.extend(f"session: {e}" for e in rep["errors"])
    if rep["undecodable_records"]["count"]:
        n = rep["undecodable_records"]["count"]
        fail.append(f"{n} records do not decode with the log's own schemas")
    if not rep["stale_inputs"]["all_handled"]:
        fail.append("a stale-input episode was not answered conservatively")
    for rid, r in rep["exposure"].get("contact_force_by_region", {}).items():
        if not r["within_limit"]:
            f, lim = r["output_force_n"], r["limit_n"]
            fail.append(f"{rid}: predicted force {f:.1f} N > limit {lim:.1f} N at output speed")
        elif not r["measured_within_limit"]:
            f, lim = r["measured_force_n"], r["measured_limit_n"]
            warn.append(f"{rid}: force at measured speed {f:.1f} N > limit {lim:.1f} N")
    for f in rep["files"]:
        if not f["complete"]:
            warn.append(f"{Path(f['file']).name} truncated: {f['summary']}")
    if dropped:
        warn.append(f"{dropped} records dropped by the recorder (queue full)")
    if rep["gaps"].get("count"):
        warn.append(f"{rep['gaps']['count']} gaps in the record")
    if rep["state_compliance"].get("percent", 100.0) < 100.0:
        warn.append(f"state compliance {rep['state_compliance']['percent']:.2f} %")
    return ("FAIL" if fail else "WARN" if warn else "PASS"), fail + warn
