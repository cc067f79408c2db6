"""The console every command prints through."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console

LOG_WIDTH = 120
"""Columns when the output is not a terminal (rich would assume 80 and fold the tables)."""


def console() -> Console:
    """A rich console; at least LOG_WIDTH columns wide when writing to a file or a pipe."""
    from rich.console import Console

    out = Console()
    if not out.is_terminal:
        out = Console(width=max(out.width, LOG_WIDTH))
    return out
