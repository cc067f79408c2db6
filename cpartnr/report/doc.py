"""The report as a small document model (sections of paragraphs, tables and figures).

The analysis modules build :class:`Section` objects; :mod:`cpartnr.report.render` turns the
same sections into markdown and into HTML, so the two outputs never disagree. Cells are
plain text here: escaping is the renderer's job (jinja2 autoescape for HTML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from cpartnr.report.stats import Interval

DASH = "–"
"""What an empty cell shows (no value, or not applicable)."""


@dataclass
class Para:
    """A paragraph of plain text, optionally ending with a link (``href``, relative)."""

    text: str
    kind: Literal["para"] = "para"
    href: str | None = None


@dataclass
class Table:
    """A table of text cells, with an optional caption and the CSV file it was saved as.

    A ``folded`` table is reference material: HTML shows it closed (``<details>``) where it
    stands; markdown puts it at the end under a heading of its caption.
    """

    headers: list[str]
    rows: list[list[str]]
    caption: str = ""
    csv: str | None = None
    kind: Literal["table"] = "table"
    folded: bool = False


@dataclass
class Figure:
    """A figure: its PNG bytes (embedded in HTML) and the files it was saved as."""

    name: str
    caption: str
    png: bytes
    files: list[str] = field(default_factory=list)
    kind: Literal["figure"] = "figure"


Block = Para | Table | Figure


@dataclass
class Section:
    """One section of the report; ``id`` is its HTML anchor."""

    id: str
    title: str
    blocks: list[Block] = field(default_factory=list)


def is_missing(value: float | None) -> bool:
    """Whether a number is absent (None or NaN)."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def num(value: float | None, digits: int = 2) -> str:
    """A number with fixed decimals, or the dash."""
    return DASH if is_missing(value) else f"{value:.{digits}f}"


def ci(interval: Interval, digits: int = 3) -> str:
    """``0.762 [0.735, 0.788]``, or the dash for an empty interval."""
    if interval.is_empty:
        return DASH
    e, lo, hi = interval.estimate, interval.low, interval.high
    return f"{e:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def pval(p: float | None) -> str:
    """A p-value as the tables print it (``<0.001`` below a thousandth)."""
    if is_missing(p):
        return DASH
    assert p is not None
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def mean_sd(mean: float | None, sd: float | None, digits: int = 2) -> str:
    """``2.06±1.35`` (the paper's dialogue length form), or the dash."""
    if is_missing(mean):
        return DASH
    return f"{num(mean, digits)}±{num(sd, digits)}"


def signed(value: float | None, digits: int = 3) -> str:
    """A difference with its sign (``+0.025``)."""
    return DASH if is_missing(value) else f"{value:+.{digits}f}"
