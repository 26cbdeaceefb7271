"""The garbage collector's pauses are timed and reported in the status."""

from __future__ import annotations

import gc
import json
import subprocess
import sys

from supervisor.core.clock import ManualClock
from supervisor.service.config import parse_config
from supervisor.service.gc_pauses import GcPauses
from supervisor.service.setup import GEN0_THRESHOLD
from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import InMemoryTransport


def test_each_collection_is_counted_by_generation_and_timed() -> None:
    pauses = GcPauses()
    pauses.install()
    try:
        gc.collect(0)
        gc.collect(2)
    finally:
        pauses.uninstall()
    assert pauses.collections[0] >= 1 and pauses.collections[2] >= 1
    assert 0 < pauses.max_ns <= pauses.total_ns
    before = list(pauses.collections)
    gc.collect()  # uninstalled: no longer counted
    assert pauses.collections == before


def test_a_running_supervisors_status_reports_its_pauses() -> None:
    config = parse_config({"supervisor_id": "s", "drones": [{"id": "d1"}], "sources": []}, "<t>")
    sup = Supervisor(config, InMemoryTransport(), ManualClock(1_800_000_000_000_000_000))
    sup.start()
    try:
        gc.collect()
        status = json.loads(sup.status())
    finally:
        sup.stop()
    assert status["gc"]["collections"][2] >= 1
    assert status["gc"]["max_pause_ms"] > 0.0
    assert gc.callbacks.count(sup.gc_pauses._on_gc) == 0  # stop() removed its hook


def test_serving_raises_the_youngest_generations_threshold() -> None:
    """In a process of its own: freezing the startup heap also sets the threshold."""
    code = (
        "import gc; from supervisor.service import setup; "
        "before = gc.get_threshold(); setup.freeze_startup_heap(); "
        "t = gc.get_threshold(); print(before[1:] == t[1:], t[0], gc.get_freeze_count() > 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", str(GEN0_THRESHOLD), "True"]
