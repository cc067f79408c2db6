"""One record per skill: who has it, how it is called, how long it takes, how it fails.

The simulator executes these records (``cpartnr.sim.skills``), the prompts show their
usage and description, the planner reads their durations (docs/semantics.md, "Agents and
skills"). Both agents have the motor skills, Wait and Done; only the human has the state
skills (Clean, Fill, Pour, PowerOn, PowerOff); ``SendMessageTool`` exists in every
condition but ``no_message``. Descriptions are in our own words.

A record's ``failures`` are its preconditions in checking order; the call checks of
:data:`~cpartnr.rules.common.CALL_FAILURES` come first for every tool. A walk takes
:func:`~cpartnr.rules.common.walk_steps`; ``limit`` cuts Navigate, Explore and Rearrange.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.protocol.tools import FailureKind, ToolSpec
from cpartnr.rules.common import PLACE_API, WRONG_USE, Failure, Reason, place_args_ok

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
    conditions_without: frozenset[str] = frozenset()

    @property
    def spec(self) -> ToolSpec:
        """What an agent is told of the tool."""
        return ToolSpec(self.name, self.usage, self.description, self.min_args, self.max_args)

    def reason(self, kind: FailureKind, **fields: object) -> Reason:
        """This skill's failure of ``kind``, its template filled (``limit`` is always given)."""
        for failure in self.failures:
            if failure.kind == kind:
                return failure.reason(limit=self.limit, **fields)
        raise KeyError(f"{self.name} has no failure {kind!r}")

    def args_fit(self, args: tuple[str, ...]) -> bool:
        """Whether the arguments have the right count (and shape, where it has one)."""
        if self.args_ok is not None:
            return self.args_ok(args)
        return self.min_args <= len(args) <= self.max_args


HELD_BY_OTHER = Failure("held_by_other", "Failed! This object is held by another agent.")
NOT_AFFORDED = Failure("not_afforded", "The targeted object does not afford the state: {state}")
TIMEOUT_NAVIGATE = "Failed to navigate! The walk takes longer than {limit} steps."
"""Ours: the original's Navigate fails with a timeout past 600 steps; this is our wording."""


def _state_too_far(verb: str) -> Failure:
    return Failure("too_far", f"Agent too far from object to {verb}: Distance {{distance}}")


def _articulated(verb: str, past: str) -> tuple[Failure, ...]:
    return (
        Failure("not_articulated",
                f"Failed to {verb}! {{name}} is not articulated - and cannot be {past}."),
        Failure("too_far",
                f"Failed to {verb}! {{name}} is occluded or too far from agent to {verb}."),
    )  # fmt: skip


def _place_like(
    name: str, description: str, execution: Execution, steps: int, limit: int | None,
    failures: tuple[Failure, ...],
) -> Skill:  # fmt: skip
    args = "<object>, <on/within>, <furniture>, <next_to or None>, <reference object or None>"
    return Skill(
        name, f"{name}[{args}]", description, 5, 5, execution, name_args=(0, 2, 4),
        optional_args=(4,), steps=steps, limit=limit, failures=failures, wrong_use=PLACE_API,
        args_ok=place_args_ok,
    )  # fmt: skip


NAVIGATE = Skill(
    "Navigate", "Navigate[<room, furniture or object>]",
    "Walk to a room, a furniture, or the furniture an object stands on.",
    1, 1, "navigate", name_args=(0,), limit=600,
    failures=(Failure("timeout", TIMEOUT_NAVIGATE), HELD_BY_OTHER),
)  # fmt: skip
EXPLORE = Skill(
    "Explore", "Explore[<room>]",
    "Walk past every furniture of a room and look at what is on and in it.",
    1, 1, "explore", name_args=(0,), limit=2_400,
    failures=(
        Failure("not_a_room", "Failed to explore! {name} is not a room."),  # ours
        Failure("timeout",
                "Explore was cut after {limit} steps, before it visited every furniture."),
    ),
)  # fmt: skip
PICK = Skill(
    "Pick", "Pick[<object>]",
    "Take an object into the gripper; stand at its furniture; one object at a time.",
    1, 1, "in_place", name_args=(0,), steps=2,
    failures=(
        Failure("gripper_full", "Failed to pick {obj}! The arm is currently grasping {other}. "
                "Make the agent place the grasped object first."),
        Failure("not_movable", "Failed to pick! This is not a movable object."),
        Failure("already_held", "Failed! This object is already held by this agent."),
        HELD_BY_OTHER,
        Failure("inside_closed", "Failed to pick! Object is in a closed furniture, "
                "you need to open the furniture first."),
        Failure("too_far", "Failed to pick! Not close enough to the object."),
    ),
)  # fmt: skip
_NO_PLACEMENT = Failure("no_placement", "No valid placements found for entity {furniture}.")
PLACE = _place_like(
    "Place",
    "Put the held object on or inside a furniture you stand at, optionally next to another.",
    "in_place", 2, None,
    (
        Failure("not_holding", "Failed to place! The agent is not holding any object."),
        Failure("holding_other", "Failed to place! The agent is not holding {obj}."),  # ours
        _NO_PLACEMENT,  # the furniture is unknown, or (after reach) lacks the relation
        Failure("too_far", "Failed to place! Not close enough to {furniture} or occluded."),
        # Ours, worded like Pick's: within a closed articulated furniture (place_checks_open).
        Failure("closed_furniture", "Failed to place! Furniture is closed, "
                "you need to open the furniture first."),
        # Ours: a next_to whose reference is not on that furniture.
        Failure("bad_reference", "Failed to place! {ref} is not on {furniture}, "
                "so nothing can be next to it."),
    ),
)  # fmt: skip
REARRANGE = _place_like(
    "Rearrange", "Go to an object, pick it, carry it to a furniture and place it there.",
    "rearrange", 0, 1_000,
    (Failure("timeout", "Rearrange was cut after {limit} steps."),),  # ours
)  # fmt: skip
"""Navigate, Pick, Navigate, Place as one action: it fails with a part's reason."""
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
        NOT_AFFORDED, _state_too_far("clean"),
        Failure("needs_faucet", "Object {obj} requires faucet to clean, "
                "but agent is not near faucet."),
    ),
)  # fmt: skip
FILL = Skill(
    "Fill", "Fill[<object>]", "Fill an object with water at a furniture with a faucet.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_filled", True),
    failures=(
        NOT_AFFORDED, _state_too_far("fill"),
        Failure("no_water", "The object is not close enough to a water source"),
    ),
)  # fmt: skip
POUR = Skill(
    "Pour", "Pour[<object>]", "Pour from the held, filled object into another one.",
    1, 1, "in_place", HUMAN_ONLY, (0,), steps=2, state=("is_filled", True),
    failures=(
        NOT_AFFORDED, _state_too_far("pour"),
        Failure("not_holding", "Unable to pour: Agent is not holding an object"),
        Failure("not_filled", "Unable to pour: The held object is not filled"),
    ),
)  # fmt: skip
"""Pour fills the target and leaves the held object filled (faithful)."""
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
    "Wait", "Wait[]", "Do nothing for a while.", 0, 0, "wait", steps=600
)  # fmt: skip
"""A delivered message ends it early with ``interrupt_on_message``."""
SEND_MESSAGE = Skill(
    MESSAGE_TOOL, "SendMessageTool[<message>]",
    "Send a message in natural language to the other agent.",
    1, 1, "engine", steps=1, conditions_without=frozenset({"no_message"}),
)  # fmt: skip
"""The engine runs it: the channel decides delivery, the feedback is the result."""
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


def tools_of(agent_id: str, condition: str) -> tuple[Skill, ...]:
    """The tools of an agent in a condition: sorted by name, ``Done`` last."""
    out = [
        s
        for s in SKILLS.values()
        if s.name != DONE_TOOL and agent_id in s.roles and condition not in s.conditions_without
    ]
    out.sort(key=lambda s: s.name)
    out.append(DONE)
    return tuple(out)
