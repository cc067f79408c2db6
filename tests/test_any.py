"""``Any`` stays out of the modules typed precisely (issue 21: under 3 per 1,000 lines).

An ``Any`` is the name used in code: not in a comment, a string or an import line. The
packages and modules below have none but the listed ones; add a module to ``TYPED`` once
its ``Any`` are gone.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cpartnr"

TYPED = (
    "__init__.py",
    "jsontypes.py",
    "errors.py",
    "plugins.py",
    "scene",
    "tasks",
    "protocol",
    "rules",
    "testing",
    "web",
    "bench",
    "agents/policy",
    "agents/scripted.py",
    "sim/engine.py",
    "sim/outcome.py",
    "sim/plugins.py",
    *(f"sim/{p.name}" for p in sorted((PACKAGE / "sim").glob("skills_*.py"))),
    "runner/merge.py",
    "runner/rundir.py",
    "runner/progress.py",
    "runner/records.py",
    "runner/summary.py",
    *(
        f"report/{p.name}"
        for p in sorted((PACKAGE / "report").glob("*.py"))
        if p.name != "timeline.py"
    ),
    *(
        f"cli/{p.name}"
        for p in sorted((PACKAGE / "cli").glob("*.py"))
        if p.name not in ("options.py", "run.py", "grid.py", "oracle.py")
    ),
)
"""Paths under ``cpartnr/`` (a folder: every module in it)."""

ALLOWED = {
    "plugins.py": 1,  # load_factory: what a plugin's factory makes is its registry's to check
    "agents/scripted.py": 1,  # make_scripted(**options): the registry's untyped keywords
}


def any_names(source: str) -> int:
    """How many times ``Any`` is used as a name in code (not imported, not in text)."""
    tree = ast.parse(source)
    return sum(
        (isinstance(node, ast.Name) and node.id == "Any")
        or (isinstance(node, ast.Attribute) and node.attr == "Any")
        for node in ast.walk(tree)
    )


def modules() -> list[Path]:
    out: list[Path] = []
    for rel in TYPED:
        path = PACKAGE / rel
        out += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return out


def test_the_typed_modules_use_no_any_but_the_listed() -> None:
    found = {}
    for path in modules():
        n = any_names(path.read_text(encoding="utf-8"))
        if n:
            found[str(path.relative_to(PACKAGE))] = n
    assert found == ALLOWED


def test_the_counter_sees_names_not_imports_comments_or_strings() -> None:
    source = (
        "from typing import Any\n"
        "x: Any = 1  # Any here is a comment\n"
        "y = 'Any'\n"
        "def f(a: dict[str, typing.Any]) -> Any: ...\n"
    )
    assert any_names(source) == 3
