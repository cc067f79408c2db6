"""What an agent is told about its tools, and the kinds of result it may be told of.

The engine hands each agent its :class:`ToolSpec` list in the episode view; the specs
themselves are the skill records of :mod:`cpartnr.rules` (docs/semantics.md, "Agents and
skills"). A failed action's result carries a :data:`FailureKind` beside its text, and a
``SendMessageTool`` call a :data:`FeedbackKind` that says exactly what the condition's
feedback text says, so agents never need to read the wording.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

FailureKind = Literal[
    "syntax_error",
    "tool_not_found",
    "wrong_use",
    "not_in_graph",
    "held_by_other",
    "gripper_full",
    "not_movable",
    "already_held",
    "inside_closed",
    "too_far",
    "not_holding",
    "holding_other",
    "no_placement",
    "closed_furniture",
    "bad_reference",
    "not_articulated",
    "not_afforded",
    "needs_faucet",
    "no_water",
    "not_filled",
    "not_a_room",
    "timeout",
    "message_empty",
]
"""Why an action failed: one kind per precondition (``inside_closed``: the object is in a
closed furniture; ``closed_furniture``: the furniture to place into is closed)."""

FeedbackKind = Literal[
    "message_unconfirmed",
    "message_delivered",
    "message_failed",
    "out_of_range",
    "partner_done",
    "message_lost",
    "message_empty",
]
"""What a send's feedback text reveals: ``message_unconfirmed`` when it does not tell
delivery (opaque), ``message_failed`` when it tells a failure but not its reason."""

FAILURE_KINDS: tuple[FailureKind, ...] = get_args(FailureKind)
FEEDBACK_KINDS: tuple[FeedbackKind, ...] = get_args(FeedbackKind)


@dataclass(frozen=True)
class ToolSpec:
    """One tool: its name, how to call it, what it does, and how many arguments it takes."""

    name: str
    usage: str
    description: str
    min_args: int
    max_args: int


@dataclass(frozen=True)
class MessageFeedback:
    """What the sender of a message learns: a kind, and the partner's room if the text says it."""

    kind: FeedbackKind
    partner_room: str | None = None
