"""`fleetsafe bench floor` runs end to end and prints its rows: figures, never asserted."""

import ast
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.service import bench_floor
from tests.service.probe_imports import non_stdlib_imports


def test_floor_probe_and_writer_import_nothing_of_fleetsafe() -> None:
    """The measuring processes run by path: the probe loads only stdlib + zenoh (and msgspec
    for `+native`, imported there only), its writer only stdlib."""
    assert non_stdlib_imports(bench_floor.PROBE) == {"zenoh", "msgspec"}
    assert non_stdlib_imports(bench_floor.WRITER) == set()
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


# Run inside the test's interpreter by the copied floor_compare.py: any import of fleetsafe's
# packages fails, and at the end none of them may be loaded.
_STANDALONE = """
import importlib.abc, runpy, sys
OURS = ("supervisor", "profiles", "replay")
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in OURS:
            raise ImportError(f"the standalone floor imported {name}")
        return None
sys.meta_path.insert(0, Refuse())
sys.path.insert(0, ".")  # as running the file by its path puts its folder first
sys.argv = ["floor_compare.py", "--drones", "3", "--duration-s", "0.4", "--warm-s", "0.3",
            "--variants", "relay,minimal", "--json"]
try:
    runpy.run_path("floor_compare.py", run_name="__main__")
except SystemExit as exc:
    assert exc.code == 0, exc.code
loaded = sorted(m for m in sys.modules if m.split(".")[0] in OURS)
assert not loaded, loaded
"""


def test_the_comparison_runs_from_its_four_files_copied_alone(tmp_path: Path) -> None:
    """The reproduction that can go upstream: floor_compare.py, floor_probe.py, floor_writer.py
    and probe_procs.py copied into an empty directory run the comparison with nothing of
    fleetsafe imported (the probe and the writer are held to that above)."""
    for f in ("floor_compare.py", "floor_probe.py", "floor_writer.py", "probe_procs.py"):
        shutil.copy(Path(bench_floor.__file__).with_name(f), tmp_path / f)
    out = subprocess.run(
        [sys.executable, "-I", "-c", _STANDALONE],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert "Python" in lines[0] and "eclipse-zenoh" in lines[0]
    relay, minimal = json.loads(lines[-1])
    assert relay["variant"] == "relay" and relay["received_served"] > 0
    assert minimal["log"]["chain_ok"] and minimal["log"]["records"] > minimal["handled"] > 0
