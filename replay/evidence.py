"""Which of the paths a reader was given are MCAP logs it can read, and why the others are not.

Every entry point that judges or shows a log (`audit`, `fleet-audit`, `replay`, `view`, `play`)
screens its paths here first: a directory stands for the `*.mcap` files under it (searched
recursively, sorted per folder), and a path that is missing, not a regular file, unreadable,
empty or does not start with the MCAP magic is *refused* with its reason instead of being read
as a log that happens to hold nothing. What is left is read; a reader that then recovers no
record at all from a file refuses it too (`refuse_unread`). No evidence is never a PASS: the
verdict rule is in replay/audit/verdict.py.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replay.reader import MAGIC

NO_EVIDENCE = "NO-EVIDENCE"
EXIT_NO_EVIDENCE = 3  # every entry point: nothing it was given could be judged


@dataclass
class Screen:
    readable: list[Path] = field(default_factory=list)
    refused: list[dict[str, str]] = field(default_factory=list)  # {"file", "reason"}
    directories: list[str] = field(default_factory=list)  # directories given, searched

    def refuse(self, path: Path, reason: str) -> None:
        self.refused.append({"file": str(path), "reason": reason})

    def lines(self) -> list[str]:
        """One line per refused path, for a terminal."""
        return [f"refused {r['file']}: {r['reason']}" for r in self.refused]


def _expand(paths: Iterable[Path], screen: Screen) -> list[Path]:
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            screen.directories.append(str(p))
            found = sorted(p.rglob("*.mcap"))
            if not found:
                screen.refuse(p, "a directory holding no *.mcap file")
            out.extend(found)
        else:
            out.append(p)
    return out


def check_file(path: Path) -> str | None:
    """Why `path` cannot be read as an MCAP log, or None when it starts like one."""
    try:
        if not path.exists():
            return "no such file"
        if not path.is_file():
            return "not a regular file"
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    if not head:
        return "empty file (0 bytes): not an MCAP file"
    if head != MAGIC:
        return f"not an MCAP file (it starts with {head.hex(' ')}, not the MCAP magic)"
    return None


def screen(paths: Iterable[Path]) -> Screen:
    s = Screen()
    for p in _expand(paths, s):
        reason = check_file(p)
        if reason is None:
            s.readable.append(p)
        else:
            s.refuse(p, reason)
    return s


def refuse_unread(files: Sequence[Mapping[str, object]]) -> list[dict[str, str]]:
    """Files that start like MCAP but from which no record could be recovered."""
    return [
        {
            "file": str(f["file"]),
            "reason": f"MCAP magic but no readable record ({f.get('error') or 'empty'})",
        }
        for f in files
        if not f.get("messages")
    ]


def refuse_or_report(paths: Iterable[Path], command: str, err: Any) -> list[Path] | None:
    """For `view` and `play`: the logs to read, or None after naming on `err` every path that
    is not one (the command then exits 2 without reading anything)."""
    s = screen(paths)
    if s.refused or not s.readable:
        for line in s.lines() or ["no MCAP log among the paths given"]:
            err.write(f"fleetsafe {command}: {line}\n")
        return None
    return s.readable
