"""Docs must be true, at least mechanically: every link and every `docs/...` path named in the
repository's text files points at a file that exists (and a `#section` at a heading it has), and
every zenoh JSON5 example in the docs parses with zenoh itself."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
DOCS_PATH = re.compile(r"(?<![\w/.-])docs/[\w./-]+\.(?:md|png|svg)")
JSON5 = re.compile(r"```json5\n(.*?)```", re.DOTALL)
TEXT_SUFFIXES = {".md", ".py", ".toml", ".json5", ".txt", ".cfg"}


def tracked() -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout
    return [REPO / line for line in out.splitlines() if Path(line).suffix in TEXT_SUFFIXES]


MARKDOWN = sorted(p for p in tracked() if p.suffix == ".md")


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text("utf-8"), flags=re.DOTALL)
    return {slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.MULTILINE)}


def shown(path: Path) -> str:
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


def broken_links(path: Path) -> list[str]:
    out = []
    text = re.sub(r"```.*?```", "", path.read_text("utf-8"), flags=re.DOTALL)
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            out.append(f"{shown(path)}: link to {target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            out.append(f"{shown(path)}: link to {target}: no such section")
    return out


@pytest.mark.parametrize("path", MARKDOWN, ids=[str(p.relative_to(REPO)) for p in MARKDOWN])
def test_markdown_links_resolve(path: Path) -> None:
    assert broken_links(path) == []


def test_docs_paths_named_anywhere_exist() -> None:
    missing = []
    for path in tracked():
        for name in DOCS_PATH.findall(path.read_text("utf-8", errors="replace")):
            if not (REPO / name.rstrip(".")).exists():
                missing.append(f"{path.relative_to(REPO)}: {name}")
    assert missing == []


def test_the_link_check_fails_on_a_missing_file(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nSee [notes](notes/missing.md) and [here](#title), [x](#nope).\n")
    assert broken_links(page) == [
        f"{page}: link to notes/missing.md: no such file",
        f"{page}: link to #nope: no such section",
    ]


def test_zenoh_json5_examples_parse() -> None:
    import zenoh

    blocks = [(p, b) for p in MARKDOWN for b in JSON5.findall(p.read_text("utf-8"))]
    assert len(blocks) >= 3  # the client-session examples of docs/deploy.md
    for path, block in blocks:
        try:
            zenoh.Config.from_json5(block)
        except zenoh.ZError as exc:
            pytest.fail(
                f"{path.relative_to(REPO)}: a json5 example zenoh refuses: {exc}"
            )  # raises on a syntax error or an unknown key
