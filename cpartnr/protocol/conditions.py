"""The experiment's conditions, defined once: ``no_message`` and the four feedback modes.

A condition says whether ``SendMessageTool`` exists and, if it does, what its sender is
told (docs/semantics.md, "The message channel"). They are ``Literal`` types with their
tuples rather than enums: a condition is written to ``run.json``, ``results.jsonl`` and
the event-log folders as its plain name, pydantic and the generated flags take the
``Literal`` as their choices, and a run directory of any earlier version loads as the same
type. Everything else names the baseline :data:`NO_MESSAGE` and asks
:func:`feedback_mode`; ``tests/protocol/test_conditions.py`` checks that the name is
written nowhere else in the code.
"""

from __future__ import annotations

from typing import Final, Literal, TypeGuard, get_args

NoMessage = Literal["no_message"]
"""The baseline: the agents have no ``SendMessageTool``."""
FeedbackMode = Literal["opaque", "binary", "causal", "traceable"]
"""What the sender of a message is told: nothing, delivered or not, why, or also where."""
Condition = Literal[NoMessage, FeedbackMode]
"""One of the five conditions of the experiment."""

NO_MESSAGE: Final[NoMessage] = get_args(NoMessage)[0]
FEEDBACK_MODES: Final[tuple[FeedbackMode, ...]] = get_args(FeedbackMode)
"""The feedback modes in the paper's order (opaque, binary, causal, traceable)."""
CONDITIONS: Final[tuple[Condition, ...]] = (NO_MESSAGE, *FEEDBACK_MODES)
"""The five conditions in the paper's order, the baseline first."""


def is_condition(value: object) -> TypeGuard[Condition]:
    """Whether ``value`` names a condition."""
    return value in CONDITIONS


def is_feedback_mode(value: object) -> TypeGuard[FeedbackMode]:
    """Whether ``value`` names a feedback mode (a condition with ``SendMessageTool``)."""
    return value in FEEDBACK_MODES


def feedback_mode(condition: Condition) -> FeedbackMode | None:
    """The condition's feedback mode; None for :data:`NO_MESSAGE` (no channel)."""
    return condition if is_feedback_mode(condition) else None


def has_channel(condition: Condition) -> bool:
    """Whether ``SendMessageTool`` exists in this condition."""
    return condition != NO_MESSAGE


def as_condition(value: str) -> Condition:
    """``value`` as a condition.

    Raises:
        ValueError: it names none (the message lists the five).
    """
    if not is_condition(value):
        raise ValueError(f"not a condition: {value!r}; use one of {', '.join(CONDITIONS)}")
    return value
