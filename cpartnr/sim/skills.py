"""One action of one agent, from its call to its result (docs/semantics.md, "Agents and skills").

The executor of the skill records of :mod:`cpartnr.rules`: a record's ``execution`` picks
one :class:`Executor`, which both runs the action (:func:`run_action`, a SimPy generator
returning a :class:`~cpartnr.sim.skills_base.SkillResult`) and says how long it will take
(:func:`planned_steps`), so the two never disagree. Checks come in this order: the tool
exists for this agent (``Tool "X" not found``), the argument count or shape (``Wrong use
of API ...``), every name is in the agent's own world graph (the fixed hint), then the
skill's own preconditions. These call failures come without the ``Unexpected failure! - ``
prefix and take no step, as the original answers them before any env step (O
tools/motor_skills/motor_skill_tool.py:109-140, agent/agent.py:196-199); a skill's own
failures are prefixed and take one step. ``Done[]`` and ``SendMessageTool`` belong to the
engine, which owns the agent's life cycle and the channel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cpartnr.protocol.actions import Action
from cpartnr.rules import (
    CALL_STEPS,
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
from cpartnr.sim.config import SimConfig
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


def as_called(config: SimConfig, action: Action) -> Action:
    """The action the simulator runs: the call itself, but for the quirk ``wait_substring``.

    With it every call whose text contains ``Wait`` is ``Wait[]`` (O llm/instruct/
    utils.py:449-450, before its bracket check), so ``SendMessageTool[Wait for me]`` waits.
    """
    if not config.quirk("wait_substring") or action.tool == WAIT.name:
        return action
    line = action.text if action.error is None else action.raw.strip().split("\n")[-1]
    if "Wait" in line:
        return Action(WAIT.name, (), raw=action.raw, thought=action.thought)
    return action


def wait(rt: Runtime, agent_id: str) -> T.SkillGen:
    """Do nothing for 602 steps (a message ends it early with ``interrupt_on_message``)."""
    yield from T.hold(rt, agent_id, WAIT.steps, rt.config.options.interrupt_on_message)
    return T.OK


def _walk_from(rt: Runtime, start: tuple[Point, str], target: str) -> tuple[int, tuple[Point, str]]:
    point, room = target_of(rt, target)
    return walk_steps(rt.geo.path(start[0], point, start[1], room).length), (point, room)


def _here(rt: Runtime, agent_id: str) -> tuple[Point, str]:
    body = rt.bodies[agent_id]
    return body.position, body.room


def _limited(steps: int, skill: Skill) -> int:
    """A skill of ``steps`` steps that fits its limit, or the step its limit cuts it at."""
    if skill.limit is None or skill.cut is None or steps <= skill.limit:
        return steps
    return skill.cut


def _plan_navigate(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    holder = rt.state.holder.get(args[0])
    if holder is not None and holder != agent_id:
        return FAILED_STEPS
    return _limited(_walk_from(rt, _here(rt, agent_id), args[0])[0], skill)


def _plan_explore(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    if args[0] not in rt.geo.room_centre:
        return skill.steps
    body = rt.bodies[agent_id]
    tour = rt.graphs[agent_id].furniture_of_room[args[0]]
    return _limited(rt.geo.tour_steps(body.position, body.room, tour), skill)


def _plan_rearrange(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    first, at_object = _walk_from(rt, _here(rt, agent_id), args[0])
    second, _ = _walk_from(rt, at_object, args[2])
    return _limited(first + SKILLS["Pick"].steps + second + SKILLS["Place"].steps, skill)


def _plan_in_place(rt: Runtime, agent_id: str, args: Args, skill: Skill) -> int:
    reason = IN_PLACE[skill.name].check(rt, agent_id, args)
    return skill.steps if reason is None else T.failed_steps(reason)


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
    action = as_called(rt.config, action)
    reason = check_call(rt, agent_id, action, tools)
    if reason is not None:
        return (yield from T.failed_check(rt, reason))
    skill = SKILLS[action.tool]
    return (yield from EXECUTORS[skill.execution].run(rt, agent_id, action.args, skill))


def planned_steps(rt: Runtime, agent_id: str, action: Action, tools: frozenset[str]) -> int:
    """How long an action will take if nothing interrupts it and no later check fails.

    The event log's ``action_started.duration``; the action's end is in ``action_ended``.
    """
    action = as_called(rt.config, action)
    if action.error is not None:
        return CALL_STEPS
    if action.tool == MESSAGE_TOOL and MESSAGE_TOOL in tools:
        # The engine sends whatever the call holds (an empty message fails in the channel).
        return SKILLS[MESSAGE_TOOL].steps
    reason = check_call(rt, agent_id, action, tools)
    if reason is not None:
        return T.failed_steps(reason)
    skill = SKILLS[action.tool]
    return EXECUTORS[skill.execution].planned(rt, agent_id, action.args, skill)
