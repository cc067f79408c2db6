"""The sequential plan as a schedule of the two agents; its makespan is the best plan's.

Each agent keeps its own actions in plan order. An action also waits for the other
agent's earlier actions it *conflicts* with: one changes a resource (an object's place,
an object's state, a furniture's open state) that the other reads or changes. Then every
resource sees the same sequence of changes as in the sequential plan, so every order the
schedule allows is a valid plan. Three kinds of edges keep the evaluation the same too:

- the actions that change what a proposition reads are chained in plan order (so its
  truth, its units and its satisfying values evolve exactly as in the sequential plan);
- for a temporal edge ``a -> b`` (and a dependency), the action that first satisfies
  ``b`` waits for the one that first satisfies ``a`` to end (strictly later, as the
  evaluator demands);
- the propositions of one Same/DifferentArg constraint share one chain.

A walk of an agent that carries an object changes where that object is (the simulator's
``is_in_room`` is positional: a held object is in its holder's room, reported at each door
the walk passes), so such a walk *writes* the carried object, and the schedule's own
evaluation reports the rooms at the steps the simulator does (:meth:`NavTable.entries`).

Waits are simulator calls too, and the schedule holds them: an agent that must wait
before an action issues whole ``Wait[]`` (602 steps) while they fit, then navigates to the
furniture it stands at (a walk of length 0: 10 steps of turning, :data:`IDLE_STEPS`) as
often as needed; before its first walk it has only ``Wait[]``. So a wait is rounded up to
whole fillers (less than 10 steps more once it has walked), every action's ``start`` and
``end`` are the steps the replay plays it at, and the makespan is the
replay's ``sim_steps`` exactly: the replay ends with both agents' ``Done[]``, which takes
no step (:data:`REPLAY_CONSTANT` is 0).

The schedule is then played on a :class:`WorldState` in time order (effects at an
action's start, as in the simulator) and scored by the evaluator; should that ever fail,
the fully sequential schedule (every action waits for the one before) is used instead
(``parallel`` is False). The runner replays the schedule in the simulator and falls back
to the sequential one if the simulator scores it otherwise.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from cpartnr.planning.compile import AGENTS, CompiledTask, start_name
from cpartnr.planning.goals import terminal_indices
from cpartnr.planning.steps import PlanStep
from cpartnr.rules import SKILLS, walk_steps
from cpartnr.tasks.constraints import arg_constrained
from cpartnr.tasks.evaluation import EvalResult, evaluate_states
from cpartnr.tasks.models import (
    DifferentArgConstraint,
    Episode,
    SameArgConstraint,
    TemporalConstraint,
)
from cpartnr.tasks.propositions import CompiledProposition
from cpartnr.tasks.state import WorldState

AGENT_ORDER = ("agent_0", "agent_1")
IDLE_STEPS = walk_steps(0.0)
"""A Navigate to the furniture the agent stands at: 10 steps of turning (the wait filler)."""
WAIT_STEPS = SKILLS["Wait"].steps
"""``Wait[]``: the filler of an agent that has not walked yet (no place to turn at)."""
REPLAY_CONSTANT = 0
"""Replay ``sim_steps`` minus makespan: the final ``Done[]`` takes no step."""
Calls = tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class ScheduledAction:
    """One plan step in the schedule.

    Attributes:
        index: its position in the sequential plan.
        step: the plan step.
        calls: the simulator calls that carry it out, with the steps each takes.
        after: plan indices of the other agent's actions that must end before it starts.
        start: its start step in the schedule (after its waits).
        end: its end step.
        waits: the filler calls (with their steps) the agent issues just before it, so
            that it starts at ``start`` (empty: it starts as soon as its agent is free).
    """

    index: int
    step: PlanStep
    calls: tuple[tuple[str, int], ...]
    after: tuple[int, ...]
    start: int
    end: int
    waits: tuple[tuple[str, int], ...] = ()

    @property
    def agent(self) -> str:
        """The agent that acts."""
        return self.step.agent


@dataclass(frozen=True)
class Schedule:
    """Both agents' actions with their waits, and the makespan (immutable).

    Attributes:
        episode_id: the episode.
        actions: every plan step, in plan order.
        makespan: the step at which the last action ends (the replay's ``sim_steps``).
        parallel: False when the fully sequential fallback was needed.
        robot_share: share of the counted units the robot satisfies in the schedule.
    """

    episode_id: str
    actions: tuple[ScheduledAction, ...]
    makespan: int
    parallel: bool = True
    robot_share: float | None = None

    def of(self, agent_id: str) -> tuple[ScheduledAction, ...]:
        """One agent's actions, in order."""
        return tuple(a for a in self.actions if a.agent == agent_id)

    @property
    def robot_steps(self) -> int:
        """Busy steps of the robot."""
        return sum(a.end - a.start for a in self.of("agent_0"))


def build_schedule(task: CompiledTask, plan: Sequence[PlanStep]) -> Schedule:
    """Schedule a sequential plan for the two agents (see the module docs)."""
    calls = [step.calls(task.nav) for step in plan]
    edges = _edges(task, plan, calls)
    timed = _timed(plan, calls, edges)
    score = _score(task.episode, task, timed)
    if score.success or not plan:
        return _schedule(task.episode, timed, True, score)
    return sequential_schedule(task, plan)


def carried(plan: Sequence[PlanStep]) -> list[str | None]:
    """Per plan step, the object its agent holds when the step starts (None: nothing)."""
    held: dict[str, str | None] = dict.fromkeys(AGENT_ORDER)
    out: list[str | None] = []
    for step in plan:
        out.append(held.get(step.agent))
        effect = step.kind.effect
        if effect == "pick":
            held[step.agent] = step.args[step.kind.obj]
        elif effect == "place":
            held[step.agent] = None
    return out


def _writes(plan: Sequence[PlanStep]) -> list[frozenset[tuple[str, str]]]:
    """What each step changes; a walk with an object in hand moves the object."""
    out = []
    for step, held in zip(plan, carried(plan), strict=True):
        writes = step.writes()
        if step.kind.effect == "navigate" and held is not None:
            writes = writes | {("item", held)}
        out.append(writes)
    return out


def sequential_schedule(task: CompiledTask, plan: Sequence[PlanStep]) -> Schedule:
    """The plan one change after another (``parallel`` False): every order is the plan's.

    Every action that changes the world waits for the one before it; a walk with empty
    hands (which changes nothing) goes as soon as its agent is free. The fallback when the
    two-agent schedule does not score as the plan does: by the schedule's own evaluation,
    or in the runner when its replay in the simulator does not succeed or does not end at
    the makespan.
    """
    calls = [step.calls(task.nav) for step in plan]
    writes = _writes(plan)
    chain: list[set[int]] = []
    last: int | None = None
    for i in range(len(plan)):
        # A walk with empty hands changes nothing: it need not wait for anyone.
        free_walk = plan[i].kind.effect == "navigate" and not writes[i]
        chain.append(set() if free_walk or last is None else {last})
        if not free_walk:
            last = i
    timed = _timed(plan, calls, chain)
    return _schedule(task.episode, timed, False, _score(task.episode, task, timed))


def _schedule(
    episode: Episode, timed: list[ScheduledAction], parallel: bool, score: EvalResult
) -> Schedule:
    makespan = max((a.end for a in timed), default=0)
    return Schedule(episode.episode_id, tuple(timed), makespan, parallel, score.robot_share)


def _edges(
    task: CompiledTask, plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]]
) -> list[set[int]]:
    """Per action, the earlier actions it must wait for."""
    n = len(plan)
    reads = [s.reads() for s in plan]
    writes = _writes(plan)
    after: list[set[int]] = [set() for _ in range(n)]
    for i in range(n):
        for j in range(i):
            if writes[j] & (reads[i] | writes[i]) or writes[i] & reads[j]:
                after[i].add(j)
    for group in _chained_resources(task):
        touching = [i for i in range(n) if writes[i] & group]
        for prev, nxt in itertools.pairwise(touching):
            after[nxt].add(prev)
    for parent, child in _ordered_pairs(task, plan, calls):
        after[child].add(parent)
    return after


def _resources(cp: CompiledProposition) -> set[tuple[str, str]]:
    kind = "state" if cp.kind == "state" else "item"
    return {(kind, h) for h in cp.reads}


def _chained_resources(task: CompiledTask) -> list[set[tuple[str, str]]]:
    """Resource groups whose writers are chained in plan order.

    A proposition needs its own chain when *when* it holds matters (a temporal edge, a
    dependency, a Same/DifferentArg constraint), or when it is judged on more than one
    object without having to hold at the end. Any other proposition reads one object
    (whose history is the same in every order) or must hold in the final state (which is
    the same in every order).
    """
    compiled = task.spec.compiled
    evaluation = task.episode.evaluation
    timed: set[int] = set(arg_constrained(evaluation))
    for con in evaluation.constraints:
        if isinstance(con, TemporalConstraint):
            timed |= {i for edge in con.args.dag_edges for i in edge}
    for dep in evaluation.dependencies:
        timed |= set(dep.proposition_indices + dep.depends_on)
    terminal = terminal_indices(evaluation)
    groups = [
        _resources(cp)
        for i, cp in enumerate(compiled)
        if i in timed or (i not in terminal and len(cp.reads) > 1)
    ]
    for con in evaluation.constraints:
        if isinstance(con, SameArgConstraint | DifferentArgConstraint):
            groups.append(
                set().union(*(_resources(compiled[i]) for i in con.args.proposition_indices))
            )
    for dep in evaluation.dependencies:
        indices = dep.proposition_indices + dep.depends_on
        groups.append(set().union(*(_resources(compiled[i]) for i in indices)))
    return groups


def _ordered_pairs(
    task: CompiledTask, plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]]
) -> list[tuple[int, int]]:
    """(parent action, child action) for each temporal edge and dependency."""
    evaluation = task.episode.evaluation
    pairs = [
        edge
        for con in evaluation.constraints
        if isinstance(con, TemporalConstraint)
        for edge in con.args.dag_edges
    ]
    for dep in evaluation.dependencies:
        for p in dep.proposition_indices:
            for d in dep.depends_on:
                pairs.append((p, d) if dep.relation_type == "before_satisfied" else (d, p))
    if not pairs:
        return []
    first = _first_satisfying_action(task, plan, calls)
    writes = _writes(plan)
    compiled = task.spec.compiled
    out: list[tuple[int, int]] = []
    for a, b in pairs:
        parent = first.get(a)
        if parent is None:
            continue
        # Every later change of what the child reads stays after the parent's action:
        # a partial change (one unit of a ``number``) is a satisfaction too.
        reads = _resources(compiled[b])
        out += [(parent, j) for j in range(parent + 1, len(plan)) if writes[j] & reads]
        child = first.get(b)
        if child is not None and parent < child:
            out.append((parent, child))
    return out


def _first_satisfying_action(
    task: CompiledTask, plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]]
) -> dict[int, int]:
    """Proposition -> the plan index whose effect first fully satisfies it (sequentially)."""
    starts, at = [], 1  # one step late, so no effect shares the initial state's step
    for c in calls:
        starts.append(at)
        at += sum(s for _, s in c)
    timed = [
        ScheduledAction(i, step, calls[i], (), starts[i], starts[i] + sum(s for _, s in calls[i]))
        for i, step in enumerate(plan)
    ]
    snapshots = _snapshots(task, timed, lambda a: str(a.index))
    result = evaluate_states(task.episode, snapshots)
    return {
        p: int(actor)
        for p, actor in enumerate(result.satisfied_by)
        if actor is not None and result.first_satisfied[p] != 0
    }


def _timed(
    plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]], after: list[set[int]]
) -> list[ScheduledAction]:
    """Each action as early as its agent and its waits allow, waits as whole fillers."""
    end: list[int] = []
    free = dict.fromkeys(AGENT_ORDER, 0)
    place: dict[str, str | None] = dict.fromkeys(AGENT_ORDER)
    out: list[ScheduledAction] = []
    for i, step in enumerate(plan):
        others = tuple(sorted(j for j in after[i] if plan[j].agent != step.agent))
        ready = max((end[j] for j in after[i]), default=0)
        waits = _fillers(place[step.agent], ready - free[step.agent])
        start = free[step.agent] + sum(s for _, s in waits)
        duration = sum(s for _, s in calls[i])
        end.append(start + duration)
        free[step.agent] = start + duration
        if step.kind.effect == "navigate" and calls[i]:
            place[step.agent] = _target(calls[i][-1][0])
        out.append(ScheduledAction(i, step, calls[i], others, start, start + duration, waits))
    return out


def _fillers(place: str | None, gap: int) -> Calls:
    """The calls that make an agent at ``place`` wait at least ``gap`` steps (fewest)."""
    if gap <= 0:
        return ()
    if place is None:
        return (("Wait[]", WAIT_STEPS),) * math.ceil(gap / WAIT_STEPS)
    # Whole Waits first (fewer decisions to replay), the rest in turns on the spot.
    waits = gap // WAIT_STEPS
    turns = math.ceil((gap - waits * WAIT_STEPS) / IDLE_STEPS)
    return (("Wait[]", WAIT_STEPS),) * waits + ((f"Navigate[{place}]", IDLE_STEPS),) * turns


def _target(call: str) -> str:
    """``Navigate[x]`` -> ``x``."""
    return call[call.index("[") + 1 : -1]


def _events(task: CompiledTask, action: ScheduledAction) -> Iterator[tuple[int, str | None]]:
    """What the simulator reports of one action: (step, room entered or None for its effect).

    An in-place action changes the world at its start; a walk reports each room it enters,
    leg by leg, at the steps the simulator's walk does.
    """
    step = action.step
    if step.kind.effect != "navigate":
        yield action.start, None
        return
    source, at = step.args[1], action.start
    for call, steps in action.calls:
        target = _target(call)
        for offset, room in task.nav.entries(source, target):
            yield at + offset, room
        source, at = target, at + steps


def _snapshots(
    task: CompiledTask,
    timed: Sequence[ScheduledAction],
    actor: Callable[[ScheduledAction], str],
) -> list[tuple[int, WorldState, str | None]]:
    """The world after every change the schedule makes, in time order, as the simulator sees it.

    Effects at an action's start; a carried object in its holder's room, from each door.
    """
    rooms = {a: task.nav.room_of(start_name(a)) for a in AGENTS}
    world = WorldState.initial(
        task.scene, task.episode, {a: r for a, r in rooms.items() if r is not None}
    )
    snapshots: list[tuple[int, WorldState, str | None]] = [(0, world.copy(), None)]
    events = [
        (at, AGENT_ORDER.index(a.agent), a.index, k, room, a)
        for a in timed
        for k, (at, room) in enumerate(_events(task, a))
    ]
    for at, _, _, _, room, action in sorted(events, key=lambda e: e[:4]):
        if room is None:
            changed = bool(action.step.apply(world))
        else:
            world.agent_room[action.agent] = room
            changed = any(world.holder.get(o) == action.agent for o in world.holder)
        if changed:
            snapshots.append((at, world.copy(), actor(action)))
    return snapshots


def _score(episode: Episode, task: CompiledTask, timed: list[ScheduledAction]) -> EvalResult:
    """The evaluator's verdict on the schedule, as the simulator would report it."""
    return evaluate_states(episode, _snapshots(task, timed, lambda a: a.agent))
