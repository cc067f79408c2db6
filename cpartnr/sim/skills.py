"""One action of one agent, from its call to its result (docs/semantics.md, "Agents and skills").

The executor of the skill records of :mod:`cpartnr.rules`: a record's ``execution`` picks
one :class:`Executor`, which both runs the action (:func:`run_action`, a SimPy generator
returning a :class:`~cpartnr.sim.skills_base.SkillResult`) and says how long it will take
(:func:`planned_steps`), so the two never disagree. Checks come in this order: the tool
exists for this agent (``Tool "X" not found``), the argument count or shape (``Wrong use
of API ...``), every name is in the agent's own world graph (the fixed hint), then the
skill's own preconditions. ``Done[]`` and ``SendMessageTool`` belong to the engine, which
owns the agent's life cycle and the channel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cpartnr.protocol.actions import Action
from cpartnr.rules import (
    FAILED_STEPS,
    MESSAGE_TOOL,
    NOT_IN_GRAPH,
    SKILLS,
    TOOL_NOT_FOUND,
    Execution,
    Reason,
    Skill,
    is_none,
    walk_steps,
)
from cpartnr.scene.geometry import Point
from cpartnr.sim import skills_base as T
from cpartnr.sim.runtime import Runtime
from cpartnr.sim.skills_move import explore, navigate, rearrange, target_of
from cpartnr.sim.skills_state import IN_PLACE, run_in_place

Args = tuple[str, ...]
WAIT = SKILLS["Wait"]


def check_call(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> Reason | None:
    """The reason a call cannot even start (unknown tool, bad arguments, unknown name)."""
    tool, args = action.tool, action.args
    skill = SKILLS.get(tool)
    if skill is None or tool not in tools:
        return TOOL_NOT_FOUND.reason(name=tool)
    if not skill.args_fit(args):
        return skill.wrong_use.reason(tool=tool, usage=skill.usage)
    graph = rt.graphs[agent_id]
    for i in skill.name_args:
        name = args[i]
        if i in skill.optional_args and is_none(name):
            continue
        if not graph.knows(name):
            return NOT_IN_GRAPH.reason(name=name)
    return None


def wait(rt: Runtime, agent_id: str) -> T.SkillGen:
    """Do nothing for 600 steps (a message ends it early with ``interrupt_on_message``)."""
    yield from T.hold(rt, agent_id, WAIT.steps, rt.config.interrupt_on_message)
    return T.OK


def _walk_from(rt: Runtime, start: tuple[Point, str], target: str) -> tuple[int, tuple[Point, str]]:
    point, room = target_of(rt, target)
    return walk_steps(rt.geo.path(start[0], point, start[1], room).length), (point, room)


def _here(rt: Runtime, agent_id: str) -> tuple[Point, str]:
    body = rt.bodies[agent_id]
    return body.position, body.room


def _limited(steps: int, skill: Skill) -> int:
    return steps if skill.limit is None else min(steps, skill.limit)


def _plan_navigate(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    return _limited(_walk_from(rt, _here(rt, agent_id), args[0])[0], skill)


def _plan_explore(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    if args[0] not in rt.geo.room_centre:
        return FAILED_STEPS
    here, total = _here(rt, agent_id), 0
    for furniture in rt.scene.furniture_of_room[args[0]]:
        steps, here = _walk_from(rt, here, furniture)
        total += steps
    return _limited(total, skill)


def _plan_rearrange(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    first, at_object = _walk_from(rt, _here(rt, agent_id), args[0])
    second, _ = _walk_from(rt, at_object, args[2])
    return _limited(first + SKILLS["Pick"].steps + second + SKILLS["Place"].steps, skill)


def _plan_in_place(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    failed = IN_PLACE[skill.name].check(rt, agent_id, args) is not None
    return FAILED_STEPS if failed else skill.steps


def _plan_fixed(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    return skill.steps


def _run_hold(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> T.SkillGen:
    return (yield from T.hold(rt, agent_id, skill.steps))


def _run_by_engine(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> T.SkillGen:
    raise ValueError(f"the engine runs {skill.name}, not the skill executor")
    yield  # pragma: no cover - makes this a generator like every other run


@dataclass(frozen=True)
class Executor:
    """How one kind of record runs, and how long it will take if nothing interrupts it."""

    run: Callable[[Runtime, str, Args, Skill], T.SkillGen]
    planned: Callable[[Runtime, str, Args, Skill], int]


EXECUTORS: dict[Execution, Executor] = {
    "navigate": Executor(lambda rt, a, args, s: navigate(rt, a, args[0]), _plan_navigate),
    "explore": Executor(lambda rt, a, args, s: explore(rt, a, args[0]), _plan_explore),
    "rearrange": Executor(lambda rt, a, args, s: rearrange(rt, a, args), _plan_rearrange),
    "wait": Executor(lambda rt, a, args, s: wait(rt, a), _plan_fixed),
    "hold": Executor(_run_hold, _plan_fixed),
    "in_place": Executor(
        lambda rt, a, args, s: run_in_place(rt, a, IN_PLACE[s.name], args), _plan_in_place
    ),
    "engine": Executor(_run_by_engine, _plan_fixed),
}
"""One executor per kind of record: the single dispatch of runs and planned durations."""


def run_action(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> T.SkillGen:
    """Run one action of an agent that has the tools ``tools``; returns its SkillResult."""
    reason = check_call(rt, agent_id, action, tools)
    if reason is not None:
        return (yield from T.failed_check(rt, reason))
    skill = SKILLS[action.tool]
    return (yield from EXECUTORS[skill.execution].run(rt, agent_id, action.args, skill))


def planned_steps(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> int:
    """How long an action will take if nothing interrupts it and no later check fails.

    The event log's ``action_started.duration``; the action's end is in ``action_ended``.
    """
    if action.error is not None:
        return FAILED_STEPS
    if action.tool == MESSAGE_TOOL and MESSAGE_TOOL in tools:
        # The engine sends whatever the call holds (an empty message fails in the channel).
        return SKILLS[MESSAGE_TOOL].steps
    if check_call(rt, agent_id, action, tools) is not None:
        return FAILED_STEPS
    skill = SKILLS[action.tool]
    return EXECUTORS[skill.execution].planned(rt, agent_id, action.args, skill)
