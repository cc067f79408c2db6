"""Scoring an episode as PARTNR does: propositions, dependencies, constraints.

The simulator builds one :class:`Evaluator` per episode and calls
:meth:`Evaluator.update` after every state change; :meth:`Evaluator.result` gives the
:class:`EvalResult` at any time (the last update is taken as the final state).
:func:`evaluate_states` computes the same result from scratch, from a list of state
snapshots; the property tests hold the two to each other.

Units: a proposition with ``number=n`` counts ``n`` units; unit ``i`` is satisfied the
first time at least ``i`` of its handles satisfy it at once while its dependency gate is
open. ``percent_complete`` is counted units over all units. A proposition is *first
satisfied* when its last unit is. Constraints (see :mod:`cpartnr.tasks.constraints`)
invalidate propositions at result time; an invalidated proposition counts 0 units.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from cpartnr.scene.models import Scene
from cpartnr.tasks.constraints import Records, arg_constrained, gates_of, invalidated
from cpartnr.tasks.models import Episode
from cpartnr.tasks.propositions import (
    compile_proposition,
    holds,
    satisfying_count,
    satisfying_values,
)
from cpartnr.tasks.state import WorldState

__all__ = ["EvalResult", "Evaluator", "evaluate_states", "holds", "holds_initially"]

ROBOT = "agent_0"


@dataclass(frozen=True)
class EvalResult:
    """The score of one episode.

    Attributes:
        percent_complete: counted units over all units, in [0, 1].
        success: whether every unit counts (percent_complete == 1).
        counted: per proposition, whether all its units count.
        first_satisfied: per proposition, the step it was first satisfied (None: never).
        satisfied_by: per proposition, the actor whose change satisfied its last unit.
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
    ) -> None:
        evaluation = episode.evaluation
        self._evaluation = evaluation
        self._props = [compile_proposition(p) for p in evaluation.propositions]
        n = len(self._props)
        self._numbers = [p.number for p in self._props]
        self._gates = gates_of(evaluation)
        self._gated = [i for i in range(n) if self._gates[i]]
        self._watched = {i: sorted(args) for i, args in arg_constrained(evaluation).items()}
        self._readers: dict[str, list[int]] = {}
        for i, prop in enumerate(self._props):
            for obj in sorted(prop.reads):
                self._readers.setdefault(obj, []).append(i)
        self._count = [0] * n
        self._holds = [False] * n
        self._first_held: list[int | None] = [None] * n
        self._released: list[int | None] = [None] * n
        self._unit_steps: list[list[int]] = [[] for _ in range(n)]
        self._unit_actors: list[list[str | None]] = [[] for _ in range(n)]
        self._first_satisfied: list[int | None] = [None] * n
        self._now_values: list[dict[str, frozenset[str]]] = [{} for _ in range(n)]
        self._values: list[dict[str, set[str]]] = [{} for _ in range(n)]
        self._updates = 0
        self.update(initial_state, step, actor)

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
            changed: the objects whose place, holder, states or next-to pairs changed
                since the previous update; None re-checks every proposition.

        Returns:
            The indices of the propositions first satisfied at this update.
        """
        u = self._updates
        self._updates += 1
        if changed is None or u == 0:
            dirty = list(range(len(self._props)))
        else:
            dirty = sorted({i for obj in changed for i in self._readers.get(obj, ())})
        for i in dirty:
            self._recheck(i, state, u)
        # A gated proposition may become checkable without any change to its own objects.
        todo = sorted(set(dirty).union(self._gated)) if self._gated else dirty
        return [i for i in todo if self._gate_open(i) and self._record(i, step, actor)]

    def _recheck(self, i: int, state: WorldState, u: int) -> None:
        prop = self._props[i]
        count = prop.count(state)
        now = count >= prop.number
        self._count[i] = count
        self._holds[i] = now
        if now and self._first_held[i] is None:
            self._first_held[i] = u
        elif not now and self._first_held[i] is not None and self._released[i] is None:
            self._released[i] = u
        if i in self._watched:
            args = self._watched[i]
            self._now_values[i] = {a: prop.values(state, a) for a in args} if now else {}

    def _gate_open(self, i: int) -> bool:
        return all(g.is_open(self._holds, self._first_held, self._released) for g in self._gates[i])

    def _record(self, i: int, step: int, actor: str | None) -> bool:
        """Record newly satisfied units; True if the proposition is first satisfied now."""
        for arg, vals in self._now_values[i].items():
            self._values[i].setdefault(arg, set()).update(vals)
        units = self._unit_steps[i]
        if self._count[i] <= len(units):
            return False
        while len(units) < self._count[i]:
            units.append(step)
            self._unit_actors[i].append(actor)
        if len(units) == self._numbers[i] and self._first_satisfied[i] is None:
            self._first_satisfied[i] = step
            return True
        return False

    @property
    def holds_now(self) -> list[bool]:
        """Per proposition, whether it holds at the last update (ignoring gates)."""
        return list(self._holds)

    def result(self) -> EvalResult:
        """The score so far, the last update taken as the final state."""
        values = [{a: frozenset(v) for a, v in d.items()} for d in self._values]
        records = Records(self._unit_steps, self._first_satisfied, values, list(self._holds))
        bad = invalidated(self._evaluation, records)
        return _make_result(self._numbers, self._unit_actors, self._first_satisfied, bad)


def _make_result(
    numbers: Sequence[int],
    unit_actors: Sequence[Sequence[str | None]],
    first_satisfied: Sequence[int | None],
    bad: Sequence[bool],
) -> EvalResult:
    total = sum(numbers)
    counted_actors = [a for i, actors in enumerate(unit_actors) if not bad[i] for a in actors]
    units = len(counted_actors)
    robot = sum(1 for a in counted_actors if a == ROBOT)
    return EvalResult(
        percent_complete=units / total,
        success=units == total,
        counted=[not bad[i] and len(a) == numbers[i] for i, a in enumerate(unit_actors)],
        first_satisfied=list(first_satisfied),
        satisfied_by=[
            a[-1] if first_satisfied[i] is not None else None for i, a in enumerate(unit_actors)
        ],
        robot_share=robot / units if units else None,
        units_total=total,
        units_counted=units,
    )


def evaluate_states(
    episode: Episode, states: Sequence[tuple[int, WorldState, str | None]]
) -> EvalResult:
    """Score an episode from scratch, from every state it went through.

    Args:
        episode: the episode.
        states: ``(step, state, actor)`` per update, the initial state first; each state
            must be its own snapshot (see :meth:`WorldState.copy`).

    Raises:
        ValueError: if ``states`` is empty.
    """
    if not states:
        raise ValueError("evaluate_states needs at least the initial state")
    evaluation = episode.evaluation
    props = evaluation.propositions
    numbers = [p.args.number for p in props]
    gates = gates_of(evaluation)
    watched = arg_constrained(evaluation)
    history: list[list[bool]] = [[] for _ in props]
    unit_steps: list[list[int]] = [[] for _ in props]
    unit_actors: list[list[str | None]] = [[] for _ in props]
    first: list[int | None] = [None] * len(props)
    values: list[dict[str, set[str]]] = [
        {a: set() for a in watched.get(i, ())} for i in range(len(props))
    ]
    for u, (step, state, actor) in enumerate(states):
        counts = [satisfying_count(p, state) for p in props]
        for i, c in enumerate(counts):
            history[i].append(c >= numbers[i])
        for i, prop in enumerate(props):
            if not all(g.is_open_in_history(history, u) for g in gates[i]):
                continue
            while len(unit_steps[i]) < counts[i]:
                unit_steps[i].append(step)
                unit_actors[i].append(actor)
            if counts[i] >= numbers[i] and first[i] is None:
                first[i] = step
            for arg in values[i]:
                values[i][arg] |= satisfying_values(prop, state, arg)
    frozen = [{a: frozenset(v) for a, v in d.items() if v} for d in values]
    records = Records(unit_steps, first, frozen, [h[-1] for h in history])
    return _make_result(numbers, unit_actors, first, invalidated(evaluation, records))


def holds_initially(episode: Episode, scene: Scene) -> list[int]:
    """The indices of the propositions that already hold at step 0 (ignoring gates)."""
    state = WorldState.initial(scene, episode)
    return [i for i, p in enumerate(episode.evaluation.propositions) if holds(p, state)]
