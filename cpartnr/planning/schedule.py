"""The sequential plan as a schedule of the two agents; its makespan is the oracle's bound.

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

The schedule is then played on a :class:`WorldState` in time order (effects at an
action's start, as in the simulator) and scored by the evaluator; should that ever fail,
the fully sequential schedule is used instead (``parallel`` is False).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from cpartnr.planning.compile import CompiledTask
from cpartnr.planning.goals import terminal_indices
from cpartnr.planning.steps import PlanStep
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


@dataclass(frozen=True)
class ScheduledAction:
    """One plan step in the schedule.

    Attributes:
        index: its position in the sequential plan.
        step: the plan step.
        calls: the simulator calls that carry it out, with the steps each takes.
        after: plan indices of the other agent's actions that must end before it starts.
        start: its start step in the schedule.
        end: its end step.
    """

    index: int
    step: PlanStep
    calls: tuple[tuple[str, int], ...]
    after: tuple[int, ...]
    start: int
    end: int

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
        makespan: the step at which the last action ends (the oracle's sim_steps bound).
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


def sequential_schedule(task: CompiledTask, plan: Sequence[PlanStep]) -> Schedule:
    """The plan one action after another (``parallel`` False): every order is the plan's.

    The fallback when the two-agent schedule does not score as the plan does: here by the
    schedule's own evaluation, and in the runner when its replay in the simulator does not
    succeed (the simulator judges ``is_in_room`` by where a carried object's holder walks,
    which the schedule's evaluation, played on action starts, does not see).
    """
    calls = [step.calls(task.nav) for step in plan]
    chain = [{i - 1} if i else set() for i in range(len(plan))]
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
    writes = [s.writes() for s in plan]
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
    return [
        (first[a], first[b])
        for a, b in pairs
        if first.get(a) is not None and first.get(b) is not None and first[a] < first[b]
    ]


def _first_satisfying_action(
    task: CompiledTask, plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]]
) -> dict[int, int]:
    """Proposition -> the plan index whose effect first fully satisfies it (sequentially)."""
    starts, at = [], 0
    for c in calls:
        starts.append(at)
        at += sum(s for _, s in c)
    world = WorldState.initial(task.scene, task.episode)
    snapshots: list[tuple[int, WorldState, str | None]] = [(0, world.copy(), None)]
    for i, step in enumerate(plan):
        if step.apply(world):
            snapshots.append((starts[i] + 1, world.copy(), str(i)))
    result = evaluate_states(task.episode, snapshots)
    return {
        p: int(actor)
        for p, actor in enumerate(result.satisfied_by)
        if actor is not None and result.first_satisfied[p] != 0
    }


def _timed(
    plan: Sequence[PlanStep], calls: list[tuple[tuple[str, int], ...]], after: list[set[int]]
) -> list[ScheduledAction]:
    end: list[int] = []
    free = dict.fromkeys(AGENT_ORDER, 0)
    out: list[ScheduledAction] = []
    for i, step in enumerate(plan):
        others = tuple(sorted(j for j in after[i] if plan[j].agent != step.agent))
        start = max([free[step.agent], *(end[j] for j in after[i])])
        duration = sum(s for _, s in calls[i])
        end.append(start + duration)
        free[step.agent] = start + duration
        out.append(ScheduledAction(i, step, calls[i], others, start, start + duration))
    return out


def _score(episode: Episode, task: CompiledTask, timed: list[ScheduledAction]) -> EvalResult:
    """The evaluator's verdict on the schedule, effects at each action's start."""
    world = WorldState.initial(task.scene, episode)
    snapshots: list[tuple[int, WorldState, str | None]] = [(0, world.copy(), None)]
    order = sorted(timed, key=lambda a: (a.start, AGENT_ORDER.index(a.agent), a.index))
    for action in order:
        if action.step.apply(world):
            snapshots.append((action.start, world.copy(), action.agent))
    return evaluate_states(episode, snapshots)
