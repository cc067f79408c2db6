"""One action of one agent, from its call to its result text (semantics.md, "Agents and skills").

:func:`run_action` is a SimPy generator: it checks the tool and its arguments, runs the
skill for its duration, and returns an :class:`~cpartnr.sim.skills_base.Outcome`. Checks
come in this order: the tool exists for this agent (``Tool "X" not found``), the argument
count (``Wrong use of API ...``), every name is in the agent's own world graph (the fixed
hint), then the skill's own preconditions. ``Done[]`` and ``SendMessageTool`` belong to
the engine, which owns the agent's life cycle and the channel.
"""

from __future__ import annotations

from cpartnr.protocol.actions import Action
from cpartnr.scene.geometry import Point
from cpartnr.sim import skills_base as T
from cpartnr.sim.runtime import Runtime, walk_steps
from cpartnr.sim.skills_move import explore, navigate, rearrange, target_of
from cpartnr.sim.skills_state import IN_PLACE, is_none, place_args_ok, run_in_place
from cpartnr.sim.tools import DONE_TOOL, MESSAGE_TOOL, SPEC_BY_NAME

NAME_ARGS: dict[str, tuple[int, ...]] = {
    "Navigate": (0,),
    "Explore": (0,),
    "Pick": (0,),
    "Place": (0, 2, 4),
    "Rearrange": (0, 2, 4),
    "Open": (0,),
    "Close": (0,),
    "Clean": (0,),
    "Fill": (0,),
    "Pour": (0,),
    "PowerOn": (0,),
    "PowerOff": (0,),
}
"""Which arguments of each tool name a room, furniture or object."""


def check_call(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> str | None:
    """The reason a call cannot even start (unknown tool, bad arguments, unknown name)."""
    tool, args = action.tool, action.args
    spec = SPEC_BY_NAME.get(tool)
    if spec is None or tool not in tools:
        return T.TOOL_NOT_FOUND.format(name=tool)
    if tool in ("Place", "Rearrange"):
        if not place_args_ok(args):
            return T.PLACE_API
    elif not spec.min_args <= len(args) <= spec.max_args:
        return T.WRONG_USE.format(tool=tool, usage=spec.usage)
    graph = rt.graphs[agent_id]
    for i in NAME_ARGS.get(tool, ()):
        name = args[i]
        if i == 4 and is_none(name):
            continue
        if not graph.knows(name):
            return T.NOT_IN_GRAPH.format(name=name)
    return None


def wait(rt: Runtime, agent_id: str) -> T.SkillGen:
    """Do nothing for 600 steps (a message ends it early with ``interrupt_on_message``)."""
    yield from T.hold(rt, agent_id, T.WAIT_STEPS, rt.config.interrupt_on_message)
    return T.OK


def run_action(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> T.SkillGen:
    """Run one action of an agent that has the tools ``tools``; returns its Outcome."""
    reason = check_call(rt, agent_id, action, tools)
    if reason is not None:
        return (yield from T.failed_check(rt, reason))
    tool, args = action.tool, action.args
    if tool == "Navigate":
        return (yield from navigate(rt, agent_id, args[0]))
    if tool == "Explore":
        return (yield from explore(rt, agent_id, args[0]))
    if tool == "Rearrange":
        return (yield from rearrange(rt, agent_id, args))
    if tool == "Wait":
        return (yield from wait(rt, agent_id))
    return (yield from run_in_place(rt, agent_id, IN_PLACE[tool], args))


def _walk_from(rt: Runtime, start: tuple[Point, str], target: str) -> tuple[int, tuple[Point, str]]:
    point, room = target_of(rt, target)
    return walk_steps(rt.geo.path(start[0], point, start[1], room).length), (point, room)


def planned_steps(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> int:
    """How long an action will take if nothing interrupts it and no later check fails.

    The event log's ``action_started.duration``; the action's end is in ``action_ended``.
    """
    if action.error is not None:
        return T.FAILED_STEPS
    if action.tool == MESSAGE_TOOL and MESSAGE_TOOL in tools:
        return T.MESSAGE_STEPS
    if check_call(rt, agent_id, action, tools) is not None:
        return T.FAILED_STEPS
    tool, args = action.tool, action.args
    body = rt.bodies[agent_id]
    here = (body.position, body.room)
    if tool == DONE_TOOL:
        return 0
    if tool == "Wait":
        return T.WAIT_STEPS
    if tool == "Navigate":
        return min(_walk_from(rt, here, args[0])[0], T.NAVIGATE_LIMIT)
    if tool == "Explore":
        if args[0] not in rt.geo.room_centre:
            return T.FAILED_STEPS
        total = 0
        for furniture in rt.scene.furniture_of_room[args[0]]:
            steps, here = _walk_from(rt, here, furniture)
            total += steps
        return min(total, T.EXPLORE_LIMIT)
    if tool == "Rearrange":
        first, at_object = _walk_from(rt, here, args[0])
        second, _ = _walk_from(rt, at_object, args[2])
        total = first + T.PICK_STEPS + second + T.PLACE_STEPS
        return min(total, T.REARRANGE_LIMIT)
    skill = IN_PLACE[tool]
    return T.FAILED_STEPS if skill.check(rt, agent_id, args) is not None else skill.steps
