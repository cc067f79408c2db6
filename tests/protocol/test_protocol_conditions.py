"""The conditions are defined once: their types, their tuples, and no copy of the baseline's name.

What the scan reads: every string constant of every module under ``cpartnr/`` (f-string
parts included), parsed with :mod:`ast`, except docstrings and the definition module
``cpartnr/protocol/conditions.py``. A constant that contains ``no_message`` and no
whitespace is a value (a condition compared with, a key, a default, a list of names) and
fails the test; one with whitespace is prose (help, a caption, an error message) and may
name the condition. Comments are not string constants and are not read; nor are tests,
docs or data files.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import get_args

import pytest

from cpartnr.protocol import conditions
from cpartnr.protocol.conditions import (
    CONDITIONS,
    FEEDBACK_MODES,
    NO_MESSAGE,
    Condition,
    FeedbackMode,
    as_condition,
    feedback_mode,
    has_channel,
)

PACKAGE = Path(__file__).resolve().parents[2] / "cpartnr"
DEFINITION = Path(conditions.__file__).resolve()
NAME = get_args(conditions.NoMessage)[0]


def _docstrings(tree: ast.AST) -> set[int]:
    """The ids of the constants that are docstrings (first statement of a module, class, def)."""
    found: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                found.add(id(body[0].value))
    return found


def literal_uses(source: str) -> list[int]:
    """The lines where a string constant (no docstring, no prose) holds the baseline's name."""
    tree = ast.parse(source)
    skip = _docstrings(tree)
    lines: list[int] = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Constant) and isinstance(node.value, str)):
            continue
        text = node.value
        if id(node) in skip or NAME not in text or any(c.isspace() for c in text):
            continue
        lines.append(node.lineno)
    return sorted(lines)


def test_the_scan_finds_values_and_leaves_prose() -> None:
    source = f'''
"""A module about {NAME}."""
def f(c):
    """Is c {NAME}?"""
    help = "change against {NAME} per category"
    if c == "{NAME}":
        return {{"{NAME}": 1}}
    return f"{NAME},opaque{{c}}"
'''
    assert literal_uses(source) == [6, 7, 8]


def test_no_module_writes_the_baseline_by_name() -> None:
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.resolve() == DEFINITION:
            continue
        for line in literal_uses(path.read_text(encoding="utf-8")):
            offenders.append(f"{path.relative_to(PACKAGE.parent)}:{line}")
    assert offenders == [], f"use cpartnr.protocol.conditions.NO_MESSAGE: {offenders}"


def test_the_tuples_are_the_types() -> None:
    assert CONDITIONS == get_args(Condition) == (NO_MESSAGE, *FEEDBACK_MODES)
    assert FEEDBACK_MODES == get_args(FeedbackMode) == ("opaque", "binary", "causal", "traceable")
    assert NO_MESSAGE == NAME


def test_feedback_mode_and_channel() -> None:
    assert feedback_mode(NO_MESSAGE) is None and not has_channel(NO_MESSAGE)
    for mode in FEEDBACK_MODES:
        assert feedback_mode(mode) == mode and has_channel(mode)


def test_as_condition_names_the_five() -> None:
    assert [as_condition(c) for c in CONDITIONS] == list(CONDITIONS)
    with pytest.raises(ValueError, match="use one of no_message, opaque"):
        as_condition("loud")


def test_the_simulator_and_the_report_share_the_definition() -> None:
    from cpartnr.report import tables
    from cpartnr.runner import summary
    from cpartnr.sim import channel, config

    assert config.CONDITIONS is CONDITIONS
    assert channel.MODES is FEEDBACK_MODES
    assert tables.CONDITION_ORDER is CONDITIONS and tables.FEEDBACK_MODES is FEEDBACK_MODES
    assert tables.BASELINE == summary.BASELINE == NO_MESSAGE
    field = config.SimConfig.model_fields["condition"]
    assert get_args(field.annotation) == CONDITIONS
