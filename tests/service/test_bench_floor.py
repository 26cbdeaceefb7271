"""`fleetsafe bench floor` runs end to end and prints its rows: figures, never asserted."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.service import bench_floor


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"relative import in {path.name}"
            roots.add((node.module or "").split(".")[0])
    return roots - set(sys.stdlib_module_names)


def test_floor_probe_and_writer_import_nothing_of_fleetsafe() -> None:
    """The measuring processes run by path: the probe loads only stdlib + zenoh (and msgspec
    for `+native`, imported there only), its writer only stdlib."""
    assert _imported_roots(bench_floor.PROBE) == {"zenoh", "msgspec"}
    assert _imported_roots(bench_floor.WRITER) == set()
    tree = ast.parse(bench_floor.PROBE.read_text(encoding="utf-8"))
    top_level = {a.name for node in tree.body if isinstance(node, ast.Import) for a in node.names}
    assert "msgspec" not in top_level
    native = next(
        n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "_native_parsers"
    )
    assert "msgspec" in {
        a.name for node in ast.walk(native) if isinstance(node, ast.Import) for a in node.names
    }


def test_bad_variant_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from supervisor.cli import main

    assert main(["bench", "floor", "--variants", "relay,minimal+nope"]) == 2
    assert "'minimal+nope': not relay or minimal" in capsys.readouterr().err
    assert main(["bench", "floor", "--variants", "relay+norec"]) == 2
    assert "the relay records nothing" in capsys.readouterr().err


def test_bench_floor_prints_a_row_per_variant_and_reads_its_log_back() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "bench", "floor", "--drones", "4",
         "--duration-s", "0.4", "--warm-s", "0.3", "--variants", "relay,minimal,minimal+native",
         "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    rows = [line.split() for line in lines if line.split()[:1] == ["4"]]
    assert [r[1] for r in rows] == ["relay", "minimal", "minimal+native"]
    results = json.loads(lines[-1])
    relay, minimal, native = results
    for r in results:
        assert r["sent_in_window"] > 0 and 0 < r["handled"] <= r["sent"]
        assert r["received_served"] > 0 and r["cpu_s"] >= 0
    assert "writer_cpu_s" not in relay
    # every input and decision reached the writer, and its file reads back with the chain intact
    for m in (minimal, native):
        assert m["log"]["chain_ok"] and not m["log"]["truncated"]
        assert m["log"]["records"] == m["writer"]["records"] > m["handled"]
        assert m["bindings"].get("pose_invalid", 0) == 0  # both parsers accept the sender's
        assert m["bindings"].get("command_invalid", 0) == 0
