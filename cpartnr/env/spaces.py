"""The spaces of the environments: observations are text, actions are tool calls.

:class:`ToolCalls` is the action space: any text of up to :data:`ACTION_MAX_CHARS`
characters is an action (one that does not parse is a parse error the agent observes, as
an LLM would), and :meth:`ToolCalls.sample` draws a well-formed call of the agent's own
tools: with ``mask=info["action_mask"]`` one of the calls that are valid now, else a tool
applied to names of the house.

The observation space is :class:`UnicodeText`, any printable character:

:class:`gymnasium.spaces.Text` builds its character tables on every construction and
samples by building an array of the whole character set, which for the ~145,000
printable code points costs about half a second and 50 ms a sample. :class:`UnicodeText`
builds the tables once per process and shares them (they are never mutated), and draws
uniform samples by index. Masked and weighted samples are gymnasium's own.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from functools import cache

import numpy as np
from gymnasium.spaces import Space, Text

from cpartnr.protocol.tools import ToolSpec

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

    def sample(self, mask: object = None, probability: object = None) -> str:
        """A random text; uniform draws by index, masked or weighted ones as gymnasium's."""
        if mask is not None or probability is not None:
            assert isinstance(mask, tuple | None) and isinstance(probability, tuple | None)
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


MESSAGE_SLOT = "<message>"
"""What stands for the message text in a valid ``SendMessageTool[<message>]`` call."""
_MESSAGE_WORDS = ("on", "my", "way", "to", "the", "I", "found", "it", "near", "done", "please")


class ToolCalls(Space[str]):
    """The action space of one agent: tool calls as text (see the module docstring).

    Args:
        tools: the agent's tools (their names and numbers of arguments), Done last.
        names: what arguments may name when sampling without a mask (rooms, furniture,
            objects); :meth:`use_names` changes them at each episode.
        max_length: the longest action text.
        seed: the sampling seed.
    """

    def __init__(
        self,
        tools: Sequence[ToolSpec],
        names: Sequence[str] = (),
        *,
        max_length: int = ACTION_MAX_CHARS,
        seed: int | None = None,
    ) -> None:
        if not tools:
            raise ValueError("an agent has at least one tool (Done)")
        self.tools = tuple(tools)
        self.names: tuple[str, ...] = tuple(names) or ("unknown",)
        self.max_length = int(max_length)
        super().__init__(dtype=str, seed=seed)

    def use_names(self, names: Sequence[str]) -> None:
        """The names arguments are drawn from when sampling without a mask."""
        self.names = tuple(names) or ("unknown",)

    @property
    def is_np_flattenable(self) -> bool:
        """Text is not flattenable."""
        return False

    def sample(self, mask: Sequence[str] | None = None, probability: object = None) -> str:
        """A well-formed call: one of ``mask`` (the valid calls now) if given, else any tool.

        ``<message>`` in a masked call becomes a few words; without a mask the tool is
        drawn among the agent's tools and each argument among :attr:`names`.
        """
        if probability is not None:
            raise ValueError("ToolCalls samples uniformly or from a mask, not by probability")
        rng = self.np_random
        if mask is not None:
            if len(mask) == 0:
                raise ValueError("an empty mask: the agent has no valid call now")
            call = str(mask[int(rng.integers(len(mask)))])
            if MESSAGE_SLOT in call:
                count = int(rng.integers(1, 6))
                words = " ".join(
                    _MESSAGE_WORDS[int(i)] for i in rng.integers(0, len(_MESSAGE_WORDS), size=count)
                )
                call = call.replace(MESSAGE_SLOT, words)
            return call
        tool = self.tools[int(rng.integers(len(self.tools)))]
        count = int(rng.integers(tool.min_args, tool.max_args + 1))
        args = [self.names[int(i)] for i in rng.integers(0, len(self.names), size=count)]
        return f"{tool.name}[{', '.join(args)}]"

    def contains(self, x: object) -> bool:
        """Any text up to ``max_length`` characters is an action (it may not parse)."""
        return isinstance(x, str) and len(x) <= self.max_length

    def __repr__(self) -> str:
        return f"ToolCalls({', '.join(t.name for t in self.tools)})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, ToolCalls)
            and self.tools == other.tools
            and self.max_length == other.max_length
        )

    __hash__ = None  # type: ignore[assignment]
