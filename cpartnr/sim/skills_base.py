"""What every skill executor shares: the skill result record, failing, and timed holding.

The texts and numbers are the skill records' (:mod:`cpartnr.rules`, docs/semantics.md,
"Agents and skills"); this module turns a record's failure into a result.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import simpy

from cpartnr.protocol.tools import FailureKind, MessageFeedback
from cpartnr.rules import CALL_STEPS, FAILED_STEPS, FAILURE_PREFIX, SUCCESS, Reason
from cpartnr.sim.runtime import Runtime

SkillGen = Generator[simpy.Event, Any, "SkillResult"]


@dataclass(frozen=True)
class SkillResult:
    """How one action ended: its text (what the agent reads), whether it worked, and why not.

    Attributes:
        text: the result text.
        success: whether the action worked.
        kind: the failed precondition's kind (None on success).
        feedback: what a ``SendMessageTool`` call's feedback revealed (None for other tools).
    """

    text: str
    success: bool
    kind: FailureKind | None = None
    feedback: MessageFeedback | None = None


OK = SkillResult(SUCCESS, True)


def fail(reason: Reason) -> SkillResult:
    """A failed action with the reason's kind.

    ``Unexpected failure! - <reason>`` for a skill-runtime failure, the bare text for a call
    failure (O tools/motor_skills/skill.py:171, motor_skill_tool.py:109-140).
    """
    text = FAILURE_PREFIX + reason.text if reason.runtime else reason.text
    return SkillResult(text, False, reason.kind)


def hold(rt: Runtime, agent_id: str, steps: int, interruptible: bool = False) -> SkillGen:
    """Spend ``steps`` steps; with ``interruptible`` a delivered message cuts it short.

    Returns (as the generator's value) a :class:`SkillResult` whose ``success`` is False when
    the hold was interrupted; the steps actually spent are ``env.now`` minus the start.
    """
    if steps <= 0:
        return OK
    env = rt.env
    event = rt.interrupts.get(agent_id) if interruptible else None
    if event is None:
        yield env.timeout(steps)
        return OK
    if event.triggered:
        return SkillResult("", False)
    start = env.now
    yield env.timeout(steps) | event
    return OK if env.now - start >= steps else SkillResult("", False)


def failed_check(rt: Runtime, reason: Reason) -> SkillGen:
    """A precondition failed: one step for a skill-runtime failure, none for a call failure."""
    if reason.runtime:
        yield rt.env.timeout(FAILED_STEPS)
    return fail(reason)


def failed_steps(reason: Reason) -> int:
    """The steps a failed precondition takes (:func:`failed_check`)."""
    return FAILED_STEPS if reason.runtime else CALL_STEPS
