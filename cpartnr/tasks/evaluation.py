"""Scoring an episode as PARTNR does: unrolled units, dependency gates, constraints.

The simulator builds one :class:`Evaluator` per episode and calls
:meth:`Evaluator.update` after every state change; :meth:`Evaluator.result` gives the
:class:`EvalResult` at any time (the last update is taken as the final state).
:func:`evaluate_states` computes the same result from scratch, from a list of state
snapshots; the property tests hold the two to each other.

The rules (docs/semantics.md, "Evaluation"; partnr-planner ``habitat_llm/agent/env/``):

- a proposition with ``number = n`` is n units (:mod:`cpartnr.tasks.unroll`); unit k holds
  when at least k of its handles satisfy it at once; ``percent_complete`` is the share of
  units that were satisfied and that no constraint invalidates; success is all of them
  (``measures.py:199-261``, ``evaluation_functions.py:649-669``);
- every update appends one *evaluated* state: a unit is true in it when it holds and all
  its dependency gates are open; a gate reads the evaluated states before this one (a
  one-step lag, ``measures.py:113-154``); a unit's first satisfaction is the first
  evaluated state where it is true;
- PARTNR evaluates every env step, so a gate that opens changes the next step's state even
  when nothing moves. Here the sequence *settles* between two updates: while the latest
  evaluated state differs from the one before, one more state is added at the next step
  (the world unchanged), until the step of the next update or a fixed point;
  :meth:`Evaluator.result` settles to a fixed point (the episode goes on after its last
  change);
- the constraints are judged at result time on the units (:mod:`cpartnr.tasks.constraints`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from cpartnr.scene.models import Scene
from cpartnr.tasks.constraints import Records, invalidated
from cpartnr.tasks.models import Episode
from cpartnr.tasks.propositions import (
    compile_proposition,
    holds,
    last_pair_holds,
    satisfying_count,
    satisfying_value,
)
from cpartnr.tasks.state import WorldState
from cpartnr.tasks.unroll import EvaluationRules, Plan, unroll

__all__ = [
    "EvalResult",
    "EvaluationRules",
    "Evaluator",
    "evaluate_states",
    "holds",
    "holds_initially",
]

ROBOT = "agent_0"

Values = Callable[[int], dict[str, str]]
"""Unit -> its constrained arguments' values in the world of the current update."""


@dataclass(frozen=True)
class EvalResult:
    """The score of one episode.

    Attributes:
        percent_complete: counted units over all units, in [0, 1].
        success: whether every unit counts (percent_complete == 1).
        counted: per proposition, whether all its units count.
        first_satisfied: per proposition, the step it was first satisfied (all its units
            at once, its gates open; None: never).
        satisfied_by: per proposition, the actor of the update that first satisfied it.
        robot_share: share of counted units first satisfied by the robot (None: none counted).
        units_total: all units of the task.
        units_counted: the units that count.
    """

    percent_complete: float
    success: bool
    counted: list[bool]
    first_satisfied: list[int | None]
    satisfied_by: list[str | None]
    robot_share: float | None
    units_total: int
    units_counted: int


class _Timeline:
    """The evaluated state sequence, summarised, and each unit's first satisfaction."""

    def __init__(self, plan: Plan) -> None:
        n = len(plan.units)
        self.plan = plan
        self.gated = any(plan.gates)
        self.last = [False] * n  # the latest evaluated state
        self.ever = [False] * n  # true in some evaluated state so far
        self.fell = [False] * n  # went from true to false between two of them
        self.sat: list[int | None] = [None] * n
        self.actor: list[str | None] = [None] * n
        self.values: list[dict[str, str]] = [{} for _ in range(n)]
        self.step = 0
        self.last_actor: str | None = None
        self.moving = False  # the latest state differs from the one before

    def clone(self) -> _Timeline:
        """A copy that can settle without changing this one."""
        out = _Timeline.__new__(_Timeline)
        out.__dict__.update(self.__dict__)
        for name in ("last", "ever", "fell", "sat", "actor"):
            setattr(out, name, list(getattr(self, name)))
        out.values = [dict(v) for v in self.values]
        return out

    def entry(
        self, step: int, actor: str | None, truth: Sequence[bool], values: Values
    ) -> list[int]:
        """Append one evaluated state; the units first satisfied in it."""
        gates, last, ever, fell = self.plan.gates, self.last, self.ever, self.fell
        new = [
            now and all(g.is_open(last, ever, fell) for g in gates[u])
            for u, now in enumerate(truth)
        ]
        firsts = []
        for u, now in enumerate(new):
            if now and self.sat[u] is None:
                self.sat[u], self.actor[u], self.values[u] = step, actor, values(u)
                firsts.append(u)
        self.moving = new != last
        for u, now in enumerate(new):
            fell[u] = fell[u] or (last[u] and not now)
            ever[u] = ever[u] or now
        self.last, self.step, self.last_actor = new, step, actor
        return firsts

    def settle(self, until: int | None, truth: Sequence[bool], values: Values) -> list[int]:
        """States at the steps after the latest, the world unchanged, while gates move."""
        out: list[int] = []
        if not self.gated:
            return out
        for _ in range(len(self.plan.units) + 2):
            step = self.step + 1
            if not self.moving or (until is not None and step >= until):
                break
            out += self.entry(step, self.last_actor, truth, values)
        return out

    def result(self, rules: EvaluationRules) -> EvalResult:
        """The score from the records so far."""
        plan = self.plan
        bad = invalidated(plan, Records(self.sat, self.values, self.last), rules)
        good = [self.sat[u] is not None and not bad[u] for u in range(len(plan.units))]
        props = max(u.orig for u in plan.units) + 1  # the originals are units 0 .. props-1
        counted = [True] * props
        for u, unit in enumerate(plan.units):
            counted[unit.orig] = counted[unit.orig] and good[u]
        units = sum(good)
        robot = sum(1 for u, ok in enumerate(good) if ok and self.actor[u] == ROBOT)
        return EvalResult(
            percent_complete=units / len(good),
            success=units == len(good),
            counted=counted,
            first_satisfied=self.sat[:props],
            satisfied_by=[self.actor[i] if self.sat[i] is not None else None for i in range(props)],
            robot_share=robot / units if units else None,
            units_total=len(good),
            units_counted=units,
        )


class Evaluator:
    """Incremental PARTNR evaluation of one episode.

    The initial state is the first update (at ``step``, by ``actor``). No pydantic object
    is touched by :meth:`update`; propositions are compiled to plain data once.
    """

    def __init__(
        self,
        episode: Episode,
        initial_state: WorldState,
        step: int = 0,
        actor: str | None = None,
        rules: EvaluationRules | None = None,
    ) -> None:
        self._rules = rules or EvaluationRules()
        self._plan = unroll(episode.evaluation, self._rules)
        self._props = [compile_proposition(p) for p in episode.evaluation.propositions]
        self._units = self._plan.units
        self._by_prop: list[list[int]] = [[] for _ in self._props]
        for u, unit in enumerate(self._units):
            self._by_prop[unit.orig].append(u)
        self._readers: dict[str, list[int]] = {}
        for i, prop in enumerate(self._props):
            for obj in sorted(prop.reads):
                self._readers.setdefault(obj, []).append(i)
        self._count = [0] * len(self._props)
        self._truth = [False] * len(self._units)
        self._witness: list[dict[str, str]] = [{} for _ in self._units]
        self._timeline = _Timeline(self._plan)
        self._updates = 0
        self.update(initial_state, step, actor)

    @property
    def rules(self) -> EvaluationRules:
        """The evaluation rules in force."""
        return self._rules

    def update(
        self,
        state: WorldState,
        step: int,
        actor: str | None,
        changed: Iterable[str] | None = None,
    ) -> list[int]:
        """Take in the state after a change; call after every state change.

        Args:
            state: the true state now (it may be the same object, mutated in place).
            step: the sim step of the change.
            actor: the agent whose action made the change (None: nobody).
            changed: the objects whose place, holder, room (held objects whose holder
                entered a room), states or next-to pairs changed since the previous
                update; None re-checks every proposition.

        Returns:
            The indices of the propositions first satisfied since the previous update.
        """
        timeline = self._timeline
        firsts = []
        if self._updates:
            firsts = timeline.settle(step, self._truth, self._witness.__getitem__)
        if changed is None or self._updates == 0:
            dirty: Iterable[int] = range(len(self._props))
        else:
            dirty = sorted({i for obj in changed for i in self._readers.get(obj, ())})
        for i in dirty:
            self._recheck(i, state)
        self._updates += 1
        firsts += timeline.entry(step, actor, self._truth, self._witness.__getitem__)
        return [u for u in firsts if u < len(self._props)]

    def _recheck(self, i: int, state: WorldState) -> None:
        prop = self._props[i]
        pairs = self._rules.count_pairs
        count = prop.count(state, pairs)
        self._count[i] = count
        last = self._rules.last_pair_result
        last_ok = last and prop.last_holds(state)
        watched = self._plan.watched
        for u in self._by_prop[i]:
            need = self._units[u].need
            now = self._truth[u] = count >= need or last_ok
            if u in watched:
                self._witness[u] = (
                    {a: prop.value(state, need, a, last, pairs) or "" for a in watched[u]}
                    if now
                    else {}
                )

    @property
    def holds_now(self) -> list[bool]:
        """Per proposition, whether it holds at the last update (ignoring gates)."""
        return [self._truth[i] for i in range(len(self._props))]

    def result(self) -> EvalResult:
        """The score so far, the last update taken as the final state."""
        timeline = self._timeline.clone()
        timeline.settle(None, self._truth, self._witness.__getitem__)
        return timeline.result(self._rules)


def evaluate_states(
    episode: Episode,
    states: Sequence[tuple[int, WorldState, str | None]],
    rules: EvaluationRules | None = None,
) -> EvalResult:
    """Score an episode from scratch, from every state it went through.

    Args:
        episode: the episode.
        states: ``(step, state, actor)`` per update, the initial state first; each state
            must be its own snapshot (see :meth:`WorldState.copy`).
        rules: the evaluation rules (default: PARTNR's, no slip reproduced).

    Raises:
        ValueError: if ``states`` is empty.
    """
    if not states:
        raise ValueError("evaluate_states needs at least the initial state")
    rules = rules or EvaluationRules()
    plan = unroll(episode.evaluation, rules)
    props = episode.evaluation.propositions
    timeline = _Timeline(plan)
    truth: list[bool] = []
    values = _values_in(episode, plan, states[0][1])
    for k, (step, state, actor) in enumerate(states):
        if k:
            timeline.settle(step, truth, values)
        counts = [satisfying_count(p, state, rules.count_pairs) for p in props]
        last = [rules.last_pair_result and last_pair_holds(p, state) for p in props]
        truth = [counts[u.orig] >= u.need or last[u.orig] for u in plan.units]
        values = _values_in(episode, plan, state, rules.last_pair_result, rules.count_pairs)
        timeline.entry(step, actor, truth, values)
    timeline.settle(None, truth, values)
    return timeline.result(rules)


def _values_in(
    episode: Episode, plan: Plan, state: WorldState, last: bool = False, pairs: bool = False
) -> Values:
    """The constrained values of each unit in ``state`` (computed on demand)."""
    props = episode.evaluation.propositions

    def values(u: int) -> dict[str, str]:
        unit = plan.units[u]
        return {
            a: satisfying_value(props[unit.orig], state, unit.need, a, last, pairs) or ""
            for a in plan.watched.get(u, ())
        }

    return values


def holds_initially(episode: Episode, scene: Scene) -> list[int]:
    """The indices of the propositions that already hold at step 0 (ignoring gates)."""
    state = WorldState.initial(scene, episode)
    return [i for i, p in enumerate(episode.evaluation.propositions) if holds(p, state)]
