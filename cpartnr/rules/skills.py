"""One record per skill: who has it, how it is called, how long it takes, how it fails.

The simulator executes these records (``cpartnr.sim.skills``), the prompts show their
usage and description, the planner reads their durations (docs/semantics.md, "Agents and
skills"). Both agents have the motor skills, Wait and Done; only the human has the state
skills (Clean, Fill, Pour, PowerOn, PowerOff); ``SendMessageTool`` exists in every
condition but ``no_message``. Descriptions are in our own words.

A record's ``failures`` are its preconditions in checking order; the call checks of
:data:`~cpartnr.rules.common.CALL_FAILURES` come first for every tool. A walk takes
:func:`~cpartnr.rules.common.walk_steps`; ``limit`` cuts Navigate, Explore and Rearrange:
the original counts its acts and fails when the count *exceeds* the limit, checked after
the act (``_cur_skill_step > max_skill_steps``, O tools/motor_skills/skill.py:162-194), so
a skill that needs at most ``limit`` steps succeeds and a longer one fails at step
``limit + 1`` (:attr:`Skill.cut`) with ``Unexpected failure! - Skill took too long to finish.``
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Literal

from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.protocol.conditions import NO_MESSAGE, Condition
from cpartnr.protocol.tools import ToolSpec
from cpartnr.rules.common import (
    PLACE_API,
    REARRANGE_API,
    TIMEOUT,
    WRONG_USE,
    Failure,
    Reason,
    place_args_ok,
)

Execution = Literal["navigate", "explore", "rearrange", "wait", "hold", "in_place", "engine"]
"""How the simulator runs a skill: a walk, Explore's tour, Rearrange's four parts, an
interruptible Wait, a plain hold, an in-place check and effect, or the engine's own
(``Done`` and ``SendMessageTool``)."""

BOTH = frozenset({ROBOT, HUMAN})
HUMAN_ONLY = frozenset({HUMAN})
DONE_TOOL = "Done"


@dataclass(frozen=True)
class Skill:
    """The whole rule of one tool.

    Attributes:
        name: the tool name.
        usage: the call syntax a prompt shows.
        description: what it does, for prompts.
        min_args: the fewest arguments.
        max_args: the most arguments.
        execution: how the simulator runs it.
        roles: the agents that have it.
        name_args: the arguments that name a room, furniture or object.
        optional_args: those of ``name_args`` that may be ``None``.
        steps: the fixed duration (a walk's duration is the walk's).
        limit: the steps after which it is cut (walking skills), or None.
        failures: the preconditions in checking order, each a kind and a text.
        wrong_use: the failure of arguments of the wrong count or shape.
        args_ok: the shape the arguments must have (None: only the count is checked).
        state: the (state, value) a state skill sets, or None.
        conditions_without: the conditions in which the tool does not exist.
    """

    name: str
    usage: str
    description: str
    min_args: int
    max_args: int
    execution: Execution
    roles: frozenset[str] = BOTH
    name_args: tuple[int, ...] = ()
    optional_args: tuple[int, ...] = ()
    steps: int = 0
    limit: int | None = None
    failures: tuple[Failure, ...] = ()
    wrong_use: Failure = WRONG_USE
    args_ok: Callable[[tuple[str, ...]], bool] | None = None
    state: tuple[str, bool] | None = None
    conditions_without: frozenset[Condition] = frozenset()

    @property
    def spec(self) -> ToolSpec:
        """What an agent is told of the tool."""
        return ToolSpec(self.name, self.usage, self.description, self.min_args, self.max_args)

    @property
    def cut(self) -> int | None:
        """The step at which the limit fails the skill: ``limit + 1`` (None: no limit)."""
        return None if self.limit is None else self.limit + 1

    def reason(self, failure_key: str, **fields: object) -> Reason:
        """This skill's failure by key (or kind), filled (``limit`` is always given)."""
        for failure in self.failures:
            if failure.name == failure_key:
                return failure.reason(limit=self.limit, **fields)
        raise KeyError(f"{self.name} has no failure {failure_key!r}")

    def args_fit(self, args: tuple[str, ...]) -> bool:
        """Whether the arguments have the right count (and shape, where it has one)."""
        if self.args_ok is not None:
            return self.args_ok(args)
        return self.min_args <= len(args) <= self.max_args


HELD_BY_OTHER = Failure("held_by_other", "Failed! This object is held by another agent.")
NOT_AFFORDED = Failure("not_afforded", "The targeted object does not afford the state: {state}")
TIMED_OUT = Failure("timeout", TIMEOUT)
"""Past the limit (O skill.py:184-194); the same text for every limited skill."""


def _state_too_far(verb: str) -> Failure:
    return Failure("too_far", f"Agent too far from object to {verb}: Distance {{distance}}")


def _articulated(verb: str, past: str) -> tuple[Failure, ...]:
    """Open's or Close's failures in the original's order and words.

    O art_obj/oracle_open_close_skill.py:108-157 (``Closed`` where the original, by a
    slip, prints ``Closeed``).
    """
    return (
        Failure("not_articulated", f"Failed to {verb}! You can't {verb} a {{name}}.",
                key="not_furniture"),
        Failure("not_articulated",
                f"Failed to {verb}! {{name}} is not articulated - and cannot be {past}."),
        Failure("too_far",
                f"Failed to {verb}! {{name}} is occluded or too far from agent to {verb}."),
    )  # fmt: skip


def _place_like(
    name: str, description: str, execution: Execution, steps: int, limit: int | None,
    failures: tuple[Failure, ...], wrong_use: Failure,
) -> Skill:  # fmt: skip
    args = "<object>, <on/within>, <furniture>, <next_to or None>, <reference object or None>"
    return Skill(
        name, f"{name}[{args}]", description, 5, 5, execution, name_args=(0, 2, 4),
        optional_args=(4,), steps=steps, limit=limit, failures=failures, wrong_use=wrong_use,
        args_ok=place_args_ok,
    )  # fmt: skip


NAVIGATE = Skill(
    "Navigate", "Navigate[<room, furniture or object>]",
    "Walk to a room, a furniture, or the furniture an object stands on.",
    1, 1, "navigate", name_args=(0,), limit=600,
    failures=(HELD_BY_OTHER, TIMED_OUT),
)  # fmt: skip
"""Toward an object the other agent holds it fails on its first step, and on arrival if
the other agent took it meanwhile (O nav/oracle_nav_skill.py:210-215, 416-444)."""
EXPLORE = Skill(
    "Explore", "Explore[<room>]",
    "Walk past every furniture of a room and look at what is on and in it.",
    1, 1, "explore", name_args=(0,), steps=2, limit=2_400, failures=(TIMED_OUT,),
)  # fmt: skip
"""The room's furniture in the agent's graph order, floor first, ending at the last one
(O explore/oracle_explore_skill.py:92, perception/perception_sim.py:89-95). A known name
that is not a room gives an empty queue: success after one act and the report, ``steps``
(O oracle_explore_skill.py:163-177). Its inner walks have no Navigate limit."""
PICK = Skill(
    "Pick", "Pick[<object>]",
    "Take an object into the gripper; stand at its furniture; one object at a time.",
    1, 1, "in_place", name_args=(0,), steps=2,
    failures=(
        Failure("already_held", "The arm is already grasping {obj}. Make the agent place the "
                "{obj} either on the floor or at its target location using the place action."),
        Failure("gripper_full", "Failed to pick {obj}! The arm is currently grasping {other}. "
                "Make the agent place the grasped object first."),
        Failure("not_movable", "Failed to pick! This is not a movable object."),
        HELD_BY_OTHER,
        Failure("inside_closed", "Failed to pick! Object is in a closed furniture, "
                "you need to open the furniture first."),
        Failure("too_far", "Failed to pick! Not close enough to the object."),
    ),
)  # fmt: skip
"""The gripper is checked first, the held object included (O pick/oracle_pick_skill.py:
113-170, utils/sim.py:259-411)."""
_NO_PLACEMENT = Failure("no_placement", "No valid placements found for entity {furniture}.")
PLACE = _place_like(
    "Place",
    "Put the held object on or inside a furniture you stand at, optionally next to another.",
    "in_place", 2, None,
    (
        Failure("not_holding", "Failed to place! The agent is not holding any object."),
        # Ours (the quirk place_any_held drops it): another object than the held one.
        Failure("holding_other", "Failed to place! The agent is not holding {obj}."),
        Failure("no_placement", "Failed to place! Place receptacle is not furniture or floor.",
                key="not_furniture"),
        Failure("too_far", "Failed to place! Not close enough to {furniture} or occluded."),
        _NO_PLACEMENT,  # the furniture lacks the relation
        # Ours, worded like Pick's: within a closed articulated furniture (place_checks_open).
        Failure("closed_furniture", "Failed to place! Furniture is closed, "
                "you need to open the furniture first."),
        Failure("bad_reference", "No valid placements found for entity {furniture}. It looks "
                "like the spatial constraint {constraint} is not feasible because the reference "
                "object {ref} either does not exist or has not yet been placed on the "
                "{furniture}. Try placing the grasped object {obj} on {furniture} without the "
                "spatial constraint {constraint}."),
    ),
    PLACE_API,
)  # fmt: skip
"""The original checks the grasp, the furniture type, the reach and the sampling, never
open or closed (O place/oracle_place_skill.py:230-330; the next_to text :319)."""
REARRANGE = _place_like(
    "Rearrange", "Go to an object, pick it, carry it to a furniture and place it there.",
    "rearrange", 0, 1_000,
    (TIMED_OUT,), REARRANGE_API,
)  # fmt: skip
"""Navigate, Pick, Navigate, Place as one action: it fails with a part's reason. Only the
outer limit applies: its walks have no Navigate limit (O rearrange/
oracle_rearrange_skill.py:215-223)."""
OPEN = Skill(
    "Open", "Open[<furniture>]", "Open an articulated furniture you stand at.",
    1, 1, "in_place", name_args=(0,), steps=3, failures=_articulated("Open", "Opened"),
)  # fmt: skip
CLOSE = Skill(
    "Close", "Close[<furniture>]", "Close an articulated furniture you stand at.",
    1, 1, "in_place", name_args=(0,), steps=3, failures=_articulated("Close", "Closed"),
)  # fmt: skip
CLEAN = Skill(
    "Clean", "Clean[<object>]", "Clean an object within reach (some need a faucet).",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_clean", True),
    failures=(
        NOT_AFFORDED,
        Failure("needs_faucet", "Object {obj} requires faucet to clean, "
                "but agent is not near faucet."),
        _state_too_far("clean"),
    ),
)  # fmt: skip
"""Affordance, faucet, then distance (O object_states/oracle_clean_skills.py:84-107); the
original names the object by its numeric sim id, we by its name."""
FILL = Skill(
    "Fill", "Fill[<object>]", "Fill an object with water at a furniture with a faucet.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_filled", True),
    failures=(
        NOT_AFFORDED,
        Failure("no_water", "The object is not close enough to a water source"),
        _state_too_far("fill"),
    ),
)  # fmt: skip
"""Affordance, faucet, then distance (O object_states/oracle_fill_skills.py:70-90)."""
POUR = Skill(
    "Pour", "Pour[<object>]", "Pour from the held, filled object into another one.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_filled", True),
    failures=(
        NOT_AFFORDED,
        Failure("not_holding", "Unable to pour: Agent is not holding an object"),
        Failure("not_filled", "Unable to pour: The held object is not filled"),
        _state_too_far("pour"),
    ),
)  # fmt: skip
"""Affordance, holding, filled, then distance (O object_states/oracle_pour_skills.py:76-105).
Pour fills the target and leaves the held object filled (O agent/env/actions.py:700-738)."""
POWER_ON = Skill(
    "PowerOn", "PowerOn[<object>]", "Switch on an object within reach.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=3, state=("is_powered_on", True),
    failures=(NOT_AFFORDED, _state_too_far("power on")),
)  # fmt: skip
POWER_OFF = Skill(
    "PowerOff", "PowerOff[<object>]", "Switch off an object within reach.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_powered_on", False),
    failures=(NOT_AFFORDED, _state_too_far("power off")),
)  # fmt: skip
WAIT = Skill(
    "Wait", "Wait[]", "Do nothing for a while.", 0, 0, "wait", steps=602,
    args_ok=lambda args: True,
)  # fmt: skip
"""600 is the threshold, done when the count exceeds it: 601 acts and the report, 602 steps
(O wait/wait_skill.py:28, 65-73). Any arguments are ignored: the original turns every Wait
call into ``Wait[]`` (O llm/instruct/utils.py:449-450). A delivered message ends it early
with ``interrupt_on_message``."""
SEND_MESSAGE = Skill(
    MESSAGE_TOOL, "SendMessageTool[<message>]",
    "Send a message in natural language to the other agent.",
    1, 1, "engine", steps=0, conditions_without=frozenset({NO_MESSAGE}),
)  # fmt: skip
"""The engine runs it: the channel decides delivery, the feedback is the result. It takes
no sim step: the original's SendMessageTool is a perception tool without a low-level action
(HoBeom/Communicative-PARTNR habitat_llm/agent/agent.py:204-206, planner/planner.py:183-185)."""
MESSAGE_STEPS = SEND_MESSAGE.steps
DONE = Skill(DONE_TOOL, "Done[]", "Stop: you think the task is finished.", 0, 0, "engine")
"""The engine runs it: it takes no time, and the agent is Done until a message wakes it."""

SKILLS: dict[str, Skill] = {
    s.name: s
    for s in (
        NAVIGATE, EXPLORE, PICK, PLACE, REARRANGE, OPEN, CLOSE, CLEAN, FILL, POUR,
        POWER_ON, POWER_OFF, WAIT, SEND_MESSAGE, DONE,
    )
}  # fmt: skip
"""Every tool, by name, in the order the tools were introduced."""


@cache
def tools_of(agent_id: str, condition: Condition) -> tuple[Skill, ...]:
    """The tools of an agent in a condition: sorted by name, ``Done`` last (computed once)."""
    out = [
        s
        for s in SKILLS.values()
        if s.name != DONE_TOOL and agent_id in s.roles and condition not in s.conditions_without
    ]
    out.sort(key=lambda s: s.name)
    out.append(DONE)
    return tuple(out)
