"""The text spaces of the environments: any printable character, long enough for an LLM.

:class:`gymnasium.spaces.Text` builds its character tables on every construction and
samples by building an array of the whole character set, which for the ~145,000
printable code points costs about half a second and 50 ms a sample. :class:`UnicodeText`
builds the tables once per process and shares them (they are never mutated), and draws
uniform samples by index. Masked and weighted samples are gymnasium's own.
"""

from __future__ import annotations

import sys
from functools import cache
from typing import Any

import numpy as np
from gymnasium.spaces import Space, Text

ACTION_MAX_CHARS = 8192
"""Longer than any ReAct answer of the models we run (256 tokens is about 1,000 characters)."""
OBSERVATION_MAX_CHARS = 1 << 20
"""An observation with the task text and a world description stays far below this."""
_LAYOUT = "\n\t\r"


@cache
def printable() -> str:
    """Every printable code point, then newline, tab and carriage return."""
    chars = [chr(c) for c in range(sys.maxunicode + 1) if chr(c).isprintable()]
    return "".join(chars) + _LAYOUT


@cache
def _tables() -> tuple[frozenset[str], tuple[str, ...], dict[str, np.int32], str]:
    # The same tables gymnasium's Text makes from a set charset (sorted by code point).
    chars = sorted(printable())
    return (
        frozenset(chars),
        tuple(chars),
        {c: np.int32(i) for i, c in enumerate(chars)},
        "".join(chars),
    )


class TextObservation(str):
    """An observation: a plain ``str`` that also names numpy's text dtype.

    PettingZoo's ``api_test`` compares every observation's ``dtype`` with its space's;
    a ``str`` has none. Everything else sees an ordinary string.
    """

    __slots__ = ()
    dtype = np.dtype(str)


class UnicodeText(Text):
    """A :class:`~gymnasium.spaces.Text` space over every printable character (and layout).

    Args:
        max_length: the longest text.
        min_length: the shortest text (0: the empty string is allowed).
        seed: the sampling seed.
    """

    def __init__(self, max_length: int, *, min_length: int = 0, seed: int | None = None) -> None:
        if not 0 <= min_length <= max_length:
            raise ValueError(f"need 0 <= min_length <= max_length, got {min_length}, {max_length}")
        self.min_length = int(min_length)
        self.max_length = int(max_length)
        self._char_set, self._char_list, self._char_index, self._char_str = _tables()
        Space.__init__(self, dtype=str, seed=seed)

    def sample(self, mask: Any = None, probability: Any = None) -> str:
        """A random text; uniform draws by index, masked or weighted ones as gymnasium's."""
        if mask is not None or probability is not None:
            return str(super().sample(mask=mask, probability=probability))
        length = int(self.np_random.integers(self.min_length, self.max_length + 1))
        picks = self.np_random.integers(0, len(self._char_list), size=length)
        chars = self._char_list
        return "".join(chars[i] for i in picks)

    def __repr__(self) -> str:
        return f"UnicodeText({self.min_length}, {self.max_length}, charset=printable)"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, UnicodeText)
            and self.min_length == other.min_length
            and self.max_length == other.max_length
        )

    __hash__ = None  # type: ignore[assignment]
