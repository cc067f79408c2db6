"""Where the data folders (tasks, prompts, domains, analysis) and the user's caches live.

In a wheel the data folders are packaged under ``cpartnr/_data``; in a source checkout
(editable install) they are the top-level folders of the repository. The caches (LLM
answers, oracle plans) are in :func:`cache_home`.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
CACHE_ENV = "CPARTNR_CACHE_DIR"


def cache_home() -> Path:
    """The folder of cpartnr's caches (LLM answers, oracle plans).

    ``$CPARTNR_CACHE_DIR`` if it is set, else ``$XDG_CACHE_HOME/cpartnr``
    (``~/.cache/cpartnr`` when that is unset). Read at each call, so a process that
    changes the variables sees the change.
    """
    own = os.environ.get(CACHE_ENV)
    if own:
        return Path(own)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cpartnr"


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
