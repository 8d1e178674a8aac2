"""Pipelines read top-down as a few named steps: no function or method in ``locmap.pipelines`` is longer
than 60 lines (ast: end_lineno - lineno + 1, decorators aside)."""

from __future__ import annotations

import ast
from pathlib import Path

import locmap.pipelines

LIMIT = 60


def _long_functions(folder: Path) -> list[str]:
    found = []
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = node.end_lineno - node.lineno + 1
                if length > LIMIT:
                    found.append(f"{path.name}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_pipeline_function_is_longer_than_60_lines():
    assert _long_functions(Path(locmap.pipelines.__file__).parent) == []


def test_the_check_finds_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    (tmp_path / "long.py").write_text(f"def f():\n{body}\n\n\ndef g():\n    return 1\n")
    assert _long_functions(tmp_path) == [f"long.py:1 f ({LIMIT + 1} lines)"]
