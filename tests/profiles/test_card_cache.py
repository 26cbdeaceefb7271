"""`fleetsafe caps`'s card cache: a hit is byte for byte the card computed, needs neither numpy
nor pydantic, and any change to what the card depends on is a miss."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from profiles import card_cache

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "profiles" / "data"


def _caps(cache: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "FLEETSAFE_CACHE_DIR": str(cache)}
    return subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "caps", *args],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip


def _entries(cache: Path) -> list[Path]:
    return sorted((cache / "cards").glob("*.json"))


def test_a_hit_is_the_computed_card_for_text_and_json(tmp_path: Path) -> None:
    for options in ((), ("--json",), ("--speed-table", "--distance", "3.5")):
        fresh = _caps(tmp_path, "--no-cache", *options)
        first = _caps(tmp_path, *options)  # a miss: computed and stored
        second = _caps(tmp_path, *options)  # a hit
        assert fresh.returncode == first.returncode == second.returncode == 0, second.stderr
        assert fresh.stdout == first.stdout == second.stdout
    assert len(_entries(tmp_path)) == 3  # --no-cache stored nothing


def test_a_hit_imports_neither_numpy_nor_pydantic(tmp_path: Path) -> None:
    assert _caps(tmp_path).returncode == 0
    probe = (
        "import sys, io, contextlib; from supervisor.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out: code = main(['caps'])\n"
        "print(code, 'numpy' in sys.modules, 'pydantic' in sys.modules, len(out.getvalue()))"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO), "FLEETSAFE_CACHE_DIR": str(tmp_path)}
    res = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=60, check=True)  # fmt: skip
    code, numpy, pydantic, size = res.stdout.split()
    assert (code, numpy, pydantic) == ("0", "False", "False") and int(size) > 1000


def test_an_edited_profile_is_a_miss_and_its_card_shows_the_edit(tmp_path: Path) -> None:
    src = (SHIPPED / "airframes" / "cognifly-carbon.toml").read_text()
    profile = tmp_path / "airframe.toml"
    profile.write_text(src)
    cache = tmp_path / "cache"
    before = _caps(cache, "--profile", str(profile))
    assert before.returncode == 0, before.stderr
    lines = []  # halve the platform's speed: a real change of value
    for line in src.splitlines():
        if line.startswith("max_speed_mps"):
            value = float(line.split("=")[1].split("#")[0])
            line = f"max_speed_mps = {value / 2}"
        lines.append(line)
    assert lines != src.splitlines()
    profile.write_text("\n".join(lines) + "\n")
    after = _caps(cache, "--profile", str(profile))
    fresh = _caps(cache, "--no-cache", "--profile", str(profile))
    assert after.returncode == 0, after.stderr
    assert after.stdout == fresh.stdout != before.stdout
    assert len(_entries(cache)) == 2


def test_another_policy_or_regions_file_is_another_key(tmp_path: Path) -> None:
    regions = tmp_path / "regions.toml"
    regions.write_bytes((SHIPPED / "body_regions.toml").read_bytes() + b"\n# a comment\n")
    base = card_cache.card_key("cognifly-carbon", "default", None, ("text",))
    assert base is not None
    assert card_cache.card_key("cognifly-carbon", "default", str(regions), ("text",)) != base
    assert card_cache.card_key("cognifly-carbon", "default", None, ("json",)) != base
    policies = sorted(p.stem for p in (SHIPPED / "policies").glob("*.toml"))
    other = next(p for p in policies if p != "default")
    assert card_cache.card_key("cognifly-carbon", other, None, ("text",)) != base
    assert card_cache.card_key("no-such-airframe", "default", None, ("text",)) is None


def test_a_corrupt_or_foreign_entry_is_a_miss_and_is_replaced(tmp_path: Path) -> None:
    good = _caps(tmp_path, "--no-cache").stdout
    assert _caps(tmp_path).returncode == 0
    (entry,) = _entries(tmp_path)
    fmt = card_cache.FORMAT
    for bad in (
        "{not json",
        json.dumps({"format": fmt, "key": "x", "card": "?"}),
        json.dumps({"format": fmt, "key": entry.stem, "card": 7}),
    ):
        entry.write_text(bad)
        res = _caps(tmp_path)
        assert res.returncode == 0 and res.stdout == good
        assert json.loads(entry.read_text())["card"] == good  # rewritten


def test_an_unwritable_cache_costs_only_the_cache(tmp_path: Path) -> None:
    blocked = tmp_path / "file-not-dir"
    blocked.write_text("")
    res = _caps(blocked)
    assert res.returncode == 0 and res.stdout == _caps(tmp_path, "--no-cache").stdout
    assert res.stderr == ""


def test_an_unreadable_profile_gives_the_loader_error_not_a_cache_error(tmp_path: Path) -> None:
    res = _caps(tmp_path, "--profile", str(tmp_path / "missing.toml"))
    assert res.returncode == 2
    missing = tmp_path / "missing.toml"
    assert (
        res.stderr.strip()
        == f"fleetsafe caps: {missing}: cannot read file: No such file or directory"
    )
    assert not _entries(tmp_path)
