"""What every skill executor shares: the skill result record, failing, and timed holding.

The texts and numbers are the skill records' (:mod:`cpartnr.rules`, docs/semantics.md,
"Agents and skills"); this module turns a record's failure into a result.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import simpy

from cpartnr.protocol.tools import FailureKind, MessageFeedback
from cpartnr.rules import CALL_STEPS, FAILED_STEPS, FAILURE_PREFIX, SUCCESS, Reason
from cpartnr.sim.runtime import Runtime

SkillGen = Generator[simpy.Event, object, "SkillResult"]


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
CUT_SHORT = SkillResult("", False)
"""A hold cut short by a message (its action decides the result text)."""


def fail(reason: Reason) -> SkillResult:
    """A failed action with the reason's kind.

    ``Unexpected failure! - <reason>`` for a skill-runtime failure, the bare text for a call
    failure (O tools/motor_skills/skill.py:171, motor_skill_tool.py:109-140).
    """
    text = FAILURE_PREFIX + reason.text if reason.runtime else reason.text
    return SkillResult(text, False, reason.kind)


class CuttableHold(simpy.AnyOf):
    """The event an interruptible hold waits on (``interrupt_on_message``).

    While an agent's process waits on one, a delivered message may cut it with
    ``Process.interrupt``. It is a condition over the hold's timeout, so the agent resumes
    one event after the timeout fires, as in the versions where the hold waited on
    ``timeout | interrupt event``: actions ending at the same instant keep their order, and
    runs with ``interrupt_on_message`` keep their results and event logs.
    """

    def __init__(self, env: simpy.Environment, steps: int) -> None:
        super().__init__(env, [env.timeout(steps)])
        self.ends_at = env.now + steps
        """The instant the hold's time is up."""


def hold(rt: Runtime, agent_id: str, steps: int, interruptible: bool = False) -> SkillGen:
    """Spend ``steps`` steps of the agent's action; an interruptible hold may be cut short.

    An interruptible hold waits on a :class:`CuttableHold`; a ``simpy.Interrupt`` of the
    agent's process (which runs its actions) ends it. Returns (as the generator's value) an
    :class:`SkillResult` whose ``success`` is False when the hold was cut; the steps actually
    spent are ``env.now`` minus the start. ``agent_id`` names the holding agent; the clock
    alone needs no more.
    """
    if steps <= 0:
        return OK
    env = rt.env
    if not interruptible:
        yield env.timeout(steps)
        return OK
    try:
        yield CuttableHold(env, steps)
    except simpy.Interrupt:
        return CUT_SHORT
    return OK


def failed_check(rt: Runtime, reason: Reason) -> SkillGen:
    """A precondition failed: one step for a skill-runtime failure, none for a call failure."""
    if reason.runtime:
        yield rt.env.timeout(FAILED_STEPS)
    return fail(reason)


def failed_steps(reason: Reason) -> int:
    """The steps a failed precondition takes (:func:`failed_check`)."""
    return FAILED_STEPS if reason.runtime else CALL_STEPS
