"""What a probe file imports beyond the standard library: the probes run by their path, so the
measuring processes load nothing of fleetsafe (bench fanout, bench floor, generator_probe)."""

import ast
import sys
from pathlib import Path


def non_stdlib_imports(path: Path | str) -> set[str]:
    """The top-level packages `path` imports that are not the standard library's."""
    path = Path(path)
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"relative import in {path.name}"
            roots.add((node.module or "").split(".")[0])
    return roots - set(sys.stdlib_module_names)
