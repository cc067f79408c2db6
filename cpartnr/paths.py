"""Where the data folders (tasks, prompts, domains, analysis) live.

In a wheel they are packaged under ``cpartnr/_data``; in a source checkout (editable
install) they are the top-level folders of the repository.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


@cache
def data_root() -> Path:
    """The folder that holds ``tasks/``, ``prompts/``, ``domains/`` and ``analysis/``."""
    packaged = _PACKAGE / "_data"
    if packaged.is_dir():
        return packaged
    return _PACKAGE.parent


def tasks_dir() -> Path:
    """The datasets folder (``<split>/scenes/*.json``, ``<split>/episodes.jsonl``)."""
    return data_root() / "tasks"


def split_dir(split: str) -> Path:
    """The folder of one split, e.g. ``tasks/val``."""
    return tasks_dir() / split


def prompts_dir() -> Path:
    """Prompt templates and feedback wordings."""
    return data_root() / "prompts"


def domains_dir() -> Path:
    """PDDL domain files."""
    return data_root() / "domains"


def analysis_dir() -> Path:
    """Reference figures from the paper, as data."""
    return data_root() / "analysis"
