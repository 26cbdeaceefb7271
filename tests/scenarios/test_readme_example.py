"""README's "Replay-driven tests" scenario file is meant to be copied: it loads and passes."""

from __future__ import annotations

import re
from pathlib import Path

from replay.scenarios.runner import run_file

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_scenario_passes(tmp_path: Path) -> None:
    text = README.read_text("utf-8")
    section = text.split("## Replay-driven tests", 1)[1].split("\n## ", 1)[0]
    (block,) = re.findall(r"```toml\n(.*?)```", section, re.DOTALL)
    path = tmp_path / "aisle-check.scenario.toml"
    path.write_text(block)
    result = run_file(path)
    assert len(result.outcomes) == 6
    result.assert_passed()
