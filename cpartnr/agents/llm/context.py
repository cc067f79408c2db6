"""Context strategies: how much of its history an LLM agent reads (``--context``).

The original shows every turn (``full``, the default). The others are ours, for the study's
next question, how agents should take in dialogue and feedback (docs/llm.md, "Context
strategies"):

- ``full``: the system text, the first user turn (the task, the world as first seen), then
  every turn. Append-only: each prompt begins with the previous one.
- ``window:K``: the first user turn with the world *as known now*, then the last K turns
  (a note says how many earlier ones are left out). Not append-only: the world text changes
  as the agent learns, and the window slides once it is full; only the system text (and
  the task text before the world) is a stable prefix.
- ``digest``: the first user turn with the world as known now, followed by a rule-based
  digest of the dialogue so far (every message sent with its delivery feedback, every
  message received, in order; no LLM call), then the latest turn only. Not append-only,
  for the same reasons.
- ``module:attr``: a plugin. ``attr`` is a callable taking a :class:`ContextInput` and
  returning a :class:`Shown`: the opening to send and how many of the oldest turns to
  leave out (the rest are shown as ``full`` shows them).

A strategy decides what is shown; the prompt budget (``context_tokens``,
``context_chars``) still shortens what it shows when that does not fit.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from cpartnr.agents.llm.prompt import Opening, PromptSet, Turn
from cpartnr.errors import CpartnrError
from cpartnr.protocol.actions import MESSAGE_TOOL, STOP_TOKEN, parse_react

DIGEST_HEADER = "What was said so far:"
DIGEST_SENT = "- You sent: {text} ({feedback})"
DIGEST_NONE = "- Nothing yet."


@dataclass(frozen=True)
class ContextInput:
    """What a strategy may read.

    Attributes:
        prompts: the pack.
        first: the opening as the first call sent it (the world as first seen).
        now: the opening rendered with the agent's world as known now.
        turns: every earlier turn, oldest first.
    """

    prompts: PromptSet
    first: Opening
    now: Opening
    turns: Sequence[Turn]


@dataclass(frozen=True)
class Shown:
    """What one call shows: the opening, and how many of the oldest turns are left out."""

    opening: Opening
    dropped: int = 0


Strategy = Callable[[ContextInput], Shown]


def full(context: ContextInput) -> Shown:
    """Every turn after the opening of the first call (the original's)."""
    return Shown(context.first)


def window(size: int) -> Strategy:
    """The world as known now and the last ``size`` turns."""

    def show(context: ContextInput) -> Shown:
        return Shown(context.now, max(0, len(context.turns) - size))

    return show


def digest_text(turns: Sequence[Turn]) -> str:
    """The digest of the dialogue in ``turns``: sends with their feedback, messages received."""
    lines = [DIGEST_HEADER]
    for turn in turns:
        action = parse_react(turn.output.split(STOP_TOKEN, 1)[0])
        if action.tool == MESSAGE_TOOL and action.args:
            lines.append(DIGEST_SENT.format(text=action.args[0], feedback=turn.result))
        lines.extend(f"- {message}" for message in turn.messages)
    if len(lines) == 1:
        lines.append(DIGEST_NONE)
    return "\n".join(lines)


def digest(context: ContextInput) -> Shown:
    """The world as known now, the digest of the dialogue before the latest turn, that turn."""
    earlier = context.turns[:-1]
    task = f"{context.now.task}\n\n{digest_text(earlier)}"
    return Shown(Opening(context.now.system, task), len(earlier))


def strategy(spec: str) -> Strategy:
    """The strategy a ``--context`` value names.

    Raises:
        CpartnrError: an unknown name, or a plugin that cannot be imported.
    """
    if spec == "full":
        return full
    if spec == "digest":
        return digest
    head, _, rest = spec.partition(":")
    if head == "window" and rest.isdigit() and int(rest) >= 1:
        return window(int(rest))
    if not (head and rest):
        raise CpartnrError(f"--context: {spec!r}: use full, window:K, digest or module:attr")
    try:
        found = getattr(importlib.import_module(head), rest)
    except (ImportError, AttributeError) as exc:
        raise CpartnrError(f"--context: {spec!r} cannot be loaded ({exc})") from None
    if not callable(found):
        raise CpartnrError(f"--context: {spec!r} is not callable")
    plugin: Strategy = found
    return plugin
