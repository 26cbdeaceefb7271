"""`fleetsafe demo --stop-at-s`: a signed fleet stop mid-run against the real supervisor
process, recorded; the audit lists the stop with its time to full obedience, and the log
(stops included) replays identically."""

from __future__ import annotations

from pathlib import Path

from replay.audit.html import render
from replay.audit.run import AuditOptions, audit_logs
from replay.rerun_core import replay_logs
from supervisor.cli import main as cli


def test_demo_stop_injection_is_obeyed_recorded_and_audited(tmp_path: Path, capsys: object) -> None:
    logs = tmp_path / "logs"
    code = cli(["demo", "--duration-s", "4", "--drones", "3", "--quiet", "--record", str(logs),
                "--separation", "speed",
                "--stop-at-s", "1.5", "--release-after-s", "1.5"])  # fmt: skip
    out = capsys.readouterr().out  # type: ignore[attr-defined]
    assert code == 0, out
    line = next(x for x in out.splitlines() if "fleet stop (hold) at" in x)
    print(line)
    assert "every drone held" in line and "released at" in line
    files = sorted(logs.glob("*.mcap"))
    result = audit_logs(files, AuditOptions(chain_process=False))
    stops = result.report["stops"]
    assert stops["count"] == 1 and stops["moved_against_count"] == 0
    (stop,) = stops["stops"]
    print(
        f"audit: stop {stop['stop_id']} ({stop['scope']}): every drone obeyed after "
        f"{stop['time_to_full_obedience_s']:.2f} s; per drone {stop['obeyed_after_s']}"
    )
    assert stop["scope"] == "fleet" and stop["drones_at_stop"] == ["d1", "d2", "d3"]
    assert stop["time_to_full_obedience_s"] is not None and stop["released_ns"] is not None
    assert result.verdict != "FAIL", result.reasons
    assert "<h2>Operator stops (1)</h2>" in render(result)
    replayed = replay_logs(files)
    assert replayed.n_diff == 0 and not replayed.errors
    assert any(b in ("stop",) for b in _bindings(files))


def _bindings(files: list[Path]) -> set[str]:
    from replay.decisions import logged_decisions

    return {d.binding for d in logged_decisions(files)}
