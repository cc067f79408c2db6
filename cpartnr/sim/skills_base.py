"""What every skill shares: result texts, limits, the outcome record and timed holding.

The failure texts are the original's where it has one (semantics.md, "Agents and skills");
the ones marked *ours* fill gaps where the original has no text we could match.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

import simpy

from cpartnr.sim.runtime import Runtime

SUCCESS = "Successful execution!"
FAILURE_PREFIX = "Unexpected failure! - "

NAVIGATE_LIMIT = 600
EXPLORE_LIMIT = 2_400
REARRANGE_LIMIT = 1_000
WAIT_STEPS = 600
PICK_STEPS = 2
PLACE_STEPS = 2
OPEN_STEPS = 3
STATE_STEPS = 2
POWER_ON_STEPS = 3
MESSAGE_STEPS = 1
FAILED_STEPS = 1
"""A failed precondition still takes one step (every action but Done takes at least one)."""

FAUCET_TYPES = frozenset(
    {"cup", "plate", "bowl", "glass", "mug", "pan", "pot", "kettle", "jug", "pitcher", "teapot"}
)
"""Object types that need water to be cleaned: Clean needs the agent at a faucet
(semantics.md: cups, plates, bowls, ...). Our list of kitchen vessels and dishes."""

NOT_IN_GRAPH = (
    "Node with name {name} not present in the graph. Use the appropriate tool to get a valid name."
)
TOOL_NOT_FOUND = 'Tool "{name}" not found'
PLACE_API = (
    "Wrong use of API for place or rearrange. Please use [<object_to_be_moved>, "
    "<spatial_relation>, <furniture/floor to be placed>, <spatial_constraint> "
    "(Optional - None otherwise), <reference_object> (Optional - None otherwise)]"
)
WRONG_USE = "Wrong use of API for {tool}. Please use {usage}"
"""Ours: a wrong argument count for any tool but Place and Rearrange."""

HELD_BY_OTHER = "Failed! This object is held by another agent."
PICK_GRASPING = (
    "Failed to pick {obj}! The arm is currently grasping {other}. "
    "Make the agent place the grasped object first."
)
PICK_NOT_MOVABLE = "Failed to pick! This is not a movable object."
PICK_ALREADY_HELD = "Failed! This object is already held by this agent."
PICK_CLOSED = (
    "Failed to pick! Object is in a closed furniture, you need to open the furniture first."
)
PICK_TOO_FAR = "Failed to pick! Not close enough to the object."
PLACE_NOT_HOLDING = "Failed to place! The agent is not holding any object."
PLACE_HOLDING_OTHER = "Failed to place! The agent is not holding {obj}."
"""Ours: the agent holds an object, but not the one named."""
PLACE_TOO_FAR = "Failed to place! Not close enough to {furniture} or occluded."
PLACE_NO_PLACEMENT = "No valid placements found for entity {furniture}."
PLACE_CLOSED = "Failed to place! Furniture is closed, you need to open the furniture first."
"""Ours, worded like Pick's: ``within`` a closed articulated furniture (``place_checks_open``)."""
PLACE_REFERENCE = "Failed to place! {ref} is not on {furniture}, so nothing can be next to it."
"""Ours: a ``next_to`` whose reference is not on that furniture."""
NOT_ARTICULATED = "Failed to {verb}! {name} is not articulated - and cannot be {past}."
TOO_FAR_TO_OPEN = "Failed to {verb}! {name} is occluded or too far from agent to {verb}."
NOT_AFFORDED = "The targeted object does not afford the state: {state}"
STATE_TOO_FAR = "Agent too far from object to {verb}: Distance {distance}"
NEEDS_FAUCET = "Object {obj} requires faucet to clean, but agent is not near faucet."
NO_WATER = "The object is not close enough to a water source"
POUR_NOT_HOLDING = "Unable to pour: Agent is not holding an object"
POUR_NOT_FILLED = "Unable to pour: The held object is not filled"
EXPLORE_NOT_ROOM = "Failed to explore! {name} is not a room."
"""Ours: Explore takes a room."""
NAVIGATE_TIMEOUT = f"Failed to navigate! The walk takes longer than {NAVIGATE_LIMIT} steps."
"""Ours: the original's Navigate fails with a timeout past 600 steps; this is our wording."""
EXPLORE_TIMEOUT = f"Explore was cut after {EXPLORE_LIMIT} steps, before it visited every furniture."
"""Ours: the 2,400-step cut of Explore."""
REARRANGE_TIMEOUT = f"Rearrange was cut after {REARRANGE_LIMIT} steps."
"""Ours: the 1,000-step cut of Rearrange."""

SkillGen = Generator[simpy.Event, Any, "Outcome"]


@dataclass(frozen=True)
class Outcome:
    """How an action ended: its result text (what the agent reads) and whether it worked."""

    text: str
    success: bool


OK = Outcome(SUCCESS, True)
CUT_SHORT = Outcome("", False)
"""A hold cut short by a message (its action decides the result text)."""


def fail(reason: str) -> Outcome:
    """A failed action: ``Unexpected failure! - <reason>``."""
    return Outcome(FAILURE_PREFIX + reason, False)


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
    :class:`Outcome` whose ``success`` is False when the hold was cut; the steps actually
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


def failed_check(rt: Runtime, reason: str) -> SkillGen:
    """A precondition failed: the action still takes one step."""
    yield rt.env.timeout(FAILED_STEPS)
    return fail(reason)
