"""``Any`` stays out of the modules typed precisely (issue 21: under 3 per 1,000 lines).

An ``Any`` is the name used in code: not in a comment, a string or an import line. No
module has one but those of ``ALLOWED``, each with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cpartnr"

TYPED = ("",)
"""Paths under ``cpartnr/`` (a folder: every module in it): the whole package."""

ALLOWED = {
    "plugins.py": 1,  # load_factory: what a plugin's factory makes is its registry's to check
    "agents/scripted.py": 1,  # make_scripted(**options): the registry's untyped keywords
    # The lazy command class: typer bundles its own click, whose types have no public name.
    "cli/options.py": 6,
    "view/episode.py": 1,  # scene_data: rows of mixed cells the web page narrows
}
LIMIT_PER_1000_LINES = 3.0
"""The issue's bound on ``Any`` over the whole package."""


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


def test_any_stays_under_three_per_1000_lines() -> None:
    names = lines = 0
    for path in modules():
        source = path.read_text(encoding="utf-8")
        names += any_names(source)
        lines += source.count("\n")
    assert 1000 * names / lines < LIMIT_PER_1000_LINES, (names, lines)


def test_the_counter_sees_names_not_imports_comments_or_strings() -> None:
    source = (
        "from typing import Any\n"
        "x: Any = 1  # Any here is a comment\n"
        "y = 'Any'\n"
        "def f(a: dict[str, typing.Any]) -> Any: ...\n"
    )
    assert any_names(source) == 3
