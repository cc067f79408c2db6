"""The code stays readable in one sitting: modules of at most 500 lines, functions of at most 60.

A function's length is counted from its ``def`` to its last line, without its docstring.
Data literals (a module-level table of records) are not functions and do not count.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cpartnr"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


def function_lengths(path: Path) -> list[tuple[str, int]]:
    """Each function of a file with its length in lines, docstring left out."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            doc = node.body[0] if node.body else None
            if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
                length -= (doc.end_lineno or doc.lineno) - doc.lineno + 1
            out.append((node.name, length))
    return out


def test_no_module_is_over_500_lines() -> None:
    long = {}
    for path in PACKAGE.rglob("*.py"):
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_MODULE_LINES:
            long[str(path.relative_to(PACKAGE))] = lines
    assert long == {}


def test_no_function_is_over_60_lines() -> None:
    long = {}
    for path in PACKAGE.rglob("*.py"):
        for name, length in function_lengths(path):
            if length > MAX_FUNCTION_LINES:
                long[f"{path.relative_to(PACKAGE)}:{name}"] = length
    assert long == {}


def test_the_measure_leaves_the_docstring_out(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(3))
    source = f'def f():\n    """Line one.\n\n    Line two.\n    """\n{body}\n'
    probe = tmp_path / "probe.py"
    probe.write_text(source, encoding="utf-8")
    assert function_lengths(probe) == [("f", 4)]
