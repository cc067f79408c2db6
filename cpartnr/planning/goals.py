"""PARTNR's evaluation as PDDL goal formulas, stage by stage.

Groundings: a handle list means "any of" and ``number`` means "at least that many", so a
proposition becomes a *disjunction* over its groundings (which ``number`` handles, which
receptacle), and the planner picks the cheapest one; nothing is fixed in advance.
``is_same_*`` shares one target; a SameArgConstraint is a disjunction over the value the
propositions share, a DifferentArgConstraint one over distinct values.

Temporal DAGs and dependencies are met by planning in *stages*: a proposition's stage is
its longest path from a root of the DAG, and stage ``k`` is planned from the state where
stage ``k - 1`` ended. The goal of a stage is an end-state formula: its own propositions,
every earlier proposition under a TerminalSatisfactionConstraint, and the conditions its
dependencies need. A Same/DifferentArg constraint is goal of the stage of its latest member;
earlier members count with the values they were satisfied with (``recorded``).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from cpartnr.planning.formula import FALSE, TRUE, Atom, Formula, conj, disj, neg
from cpartnr.tasks.models import (
    DifferentArgConstraint,
    Evaluation,
    SameArgConstraint,
    TemporalConstraint,
    TerminalSatisfactionConstraint,
)
from cpartnr.tasks.propositions import CompiledProposition

MAX_GROUNDINGS = 4096
"""More disjuncts than this in one formula is an error, not a slow translation."""

STATE_ATOMS = {
    "is_clean": "clean",
    "is_dirty": "dirty",
    "is_filled": "filled",
    "is_empty": "empty",
    "is_powered_on": "powered-on",
    "is_powered_off": "powered-off",
}
"""State proposition -> the domain predicate that says it."""

Recorded = Mapping[int, Mapping[str, frozenset[str]]]
"""Per proposition of an earlier stage: argument name -> values it was satisfied with."""


class GoalError(ValueError):
    """An evaluation the compiler cannot turn into goals (a cycle, too many groundings)."""


@dataclass(frozen=True)
class GoalContext:
    """What the goal formulas may name: the problem's items and furniture.

    Attributes:
        items: the movable objects of the problem.
        furniture: the furniture (floors included) of the problem.
        room_furniture: room id -> the problem's furniture in that room.
        floors: the problem's floor furniture.
    """

    items: frozenset[str]
    furniture: frozenset[str]
    room_furniture: Mapping[str, tuple[str, ...]]
    floors: tuple[str, ...]


# --- one proposition ------------------------------------------------------------------


def unit(
    cp: CompiledProposition, function: str, handle: str, target: str, ctx: GoalContext
) -> Formula:
    """The condition that ``handle`` satisfies the proposition with ``target``."""
    if handle not in ctx.items:
        return FALSE
    kind = cp.kind
    if kind == "state":
        return Atom(STATE_ATOMS[function], (handle,))
    if kind == "next_to":
        return Atom("next-to", (handle, target)) if target in ctx.items else FALSE
    if kind == "room":
        places = ctx.room_furniture.get(target, ())
        return disj(Atom(rel, (handle, f)) for f in places for rel in ("on", "inside"))
    if target not in ctx.furniture:
        return FALSE
    if kind == "floor":
        # The evaluator asks only for the furniture (a floor supports nothing but on).
        return disj(Atom(rel, (handle, target)) for rel in ("on", "inside"))
    return Atom("inside" if kind == "within" else "on", (handle, target))


def target_domain(cp: CompiledProposition, handle: str, ctx: GoalContext) -> tuple[str, ...]:
    """The targets a handle may satisfy the proposition with."""
    if cp.kind == "state":
        return (handle,)
    if cp.kind == "floor":
        return ctx.floors
    return cp.targets


def holds(
    cp: CompiledProposition,
    function: str,
    ctx: GoalContext,
    handle: str | None = None,
    target: str | None = None,
) -> Formula:
    """The proposition holds; with ``handle``/``target``, it holds *with* that value.

    "With a value" is the evaluator's notion (``satisfying_values``): the handle is one of
    the satisfying handles, or the target is one some satisfying handle uses (with
    ``is_same_*``: the shared target).
    """
    n = cp.number
    subsets = [s for s in itertools.combinations(cp.handles, n) if handle is None or handle in s]
    if cp.same:
        targets = (target,) if target is not None else _shared_targets(cp, ctx)
        options = (
            conj(unit(cp, function, h, t, ctx) for h in subset)
            for t in targets
            for subset in subsets
        )
        return _bounded_disj(options)
    if target is None:
        return _bounded_disj(conj(_any_target(cp, function, h, ctx) for h in s) for s in subsets)
    # One member of the subset uses ``target``; any satisfying set can be rearranged so.
    options = (
        conj(
            [unit(cp, function, star, target, ctx)]
            + [_any_target(cp, function, h, ctx) for h in subset if h != star]
        )
        for subset in subsets
        for star in subset
    )
    return _bounded_disj(options)


def _shared_targets(cp: CompiledProposition, ctx: GoalContext) -> tuple[str, ...]:
    return ctx.floors if cp.kind == "floor" else cp.targets


def _any_target(cp: CompiledProposition, function: str, handle: str, ctx: GoalContext) -> Formula:
    return disj(unit(cp, function, handle, t, ctx) for t in target_domain(cp, handle, ctx))


def _bounded_disj(options: Iterable[Formula]) -> Formula:
    out: list[Formula] = []
    for option in options:
        out.append(option)
        if len(out) > MAX_GROUNDINGS:
            raise GoalError(f"a proposition has more than {MAX_GROUNDINGS} groundings")
    return disj(out)


# --- values for Same/DifferentArg -----------------------------------------------------


def value_domain(cp: CompiledProposition, arg: str, ctx: GoalContext) -> tuple[str, ...]:
    """The values argument ``arg`` can be satisfied with."""
    role = cp.arg_roles.get(arg)
    if role == "handles":
        return cp.handles
    if role == "targets":
        return _shared_targets(cp, ctx)
    scalar = cp.scalars.get(arg)
    return () if scalar is None else (scalar,)


def satisfied_with(
    cp: CompiledProposition, function: str, arg: str, value: str, ctx: GoalContext
) -> Formula:
    """The proposition holds with ``value`` as (one of) the values of ``arg``."""
    role = cp.arg_roles.get(arg)
    if role == "handles":
        return holds(cp, function, ctx, handle=value)
    if role == "targets":
        return holds(cp, function, ctx, target=value)
    return holds(cp, function, ctx) if cp.scalars.get(arg) == value else FALSE


@dataclass(frozen=True)
class Member:
    """One proposition of a Same/DifferentArg constraint.

    ``recorded`` is None for a proposition of the stage being planned; for one of an
    earlier stage it holds the values it was satisfied with.
    """

    cp: CompiledProposition
    function: str
    arg: str
    recorded: frozenset[str] | None = None

    def domain(self, ctx: GoalContext) -> tuple[str, ...]:
        """The values this member may take."""
        if self.recorded is not None:
            return tuple(sorted(self.recorded))
        return value_domain(self.cp, self.arg, ctx)

    def with_value(self, value: str, ctx: GoalContext) -> Formula:
        """This member is satisfied with ``value``."""
        if self.recorded is not None:
            return TRUE if value in self.recorded else FALSE
        return satisfied_with(self.cp, self.function, self.arg, value, ctx)


def same_arg(members: Sequence[Member], ctx: GoalContext) -> Formula:
    """Some value is shared by every member (the evaluator's most common value then wins)."""
    common = set(members[0].domain(ctx))
    for m in members[1:]:
        common &= set(m.domain(ctx))
    return _bounded_disj(conj(m.with_value(v, ctx) for m in members) for v in sorted(common))


def different_arg(members: Sequence[Member], ctx: GoalContext) -> Formula:
    """The members are satisfied with pairwise different values (a perfect matching)."""
    domains = [m.domain(ctx) for m in members]
    assignments = (a for a in itertools.product(*domains) if len(set(a)) == len(a))
    return _bounded_disj(
        conj(m.with_value(v, ctx) for m, v in zip(members, a, strict=True)) for a in assignments
    )


# --- stages ---------------------------------------------------------------------------


def stages_of(evaluation: Evaluation) -> tuple[int, ...]:
    """Each proposition's stage: its longest path through the ordering edges.

    Edges: TemporalConstraint ``a -> b`` (strict); dependencies: ``after_satisfied`` and
    ``while_satisfied`` put the proposition at or after what it depends on,
    ``after_unsatisfied`` strictly after, ``before_satisfied`` strictly before.

    Raises:
        GoalError: if the edges form a cycle.
    """
    n = len(evaluation.propositions)
    edges: list[tuple[int, int, int]] = []
    for con in evaluation.constraints:
        if isinstance(con, TemporalConstraint):
            edges += [(a, b, 1) for a, b in con.args.dag_edges]
    for dep in evaluation.dependencies:
        for p in dep.proposition_indices:
            for d in dep.depends_on:
                if dep.relation_type == "before_satisfied":
                    edges.append((p, d, 1))
                else:
                    edges.append((d, p, 0 if dep.relation_type != "after_unsatisfied" else 1))
    stage = [0] * n
    for _ in range(n + 1):
        changed = False
        for a, b, w in edges:
            if stage[a] + w > stage[b]:
                stage[b] = stage[a] + w
                changed = True
        if not changed:
            return tuple(stage)
    raise GoalError("the temporal constraints and dependencies form a cycle")


def terminal_indices(evaluation: Evaluation) -> set[int]:
    """Propositions under a TerminalSatisfactionConstraint."""
    out: set[int] = set()
    for con in evaluation.constraints:
        if isinstance(con, TerminalSatisfactionConstraint):
            out |= set(con.args.proposition_indices)
    return out


@dataclass(frozen=True)
class GoalSpec:
    """Everything the stage goals are built from, for one episode."""

    evaluation: Evaluation
    compiled: tuple[CompiledProposition, ...]
    stage_of: tuple[int, ...]
    ctx: GoalContext

    @property
    def stage_count(self) -> int:
        """How many stages the episode is planned in."""
        return max(self.stage_of) + 1

    def holds(self, i: int) -> Formula:
        """Proposition ``i`` holds."""
        return holds(self.compiled[i], self.evaluation.propositions[i].function, self.ctx)

    def stage_goal(self, stage: int, recorded: Recorded) -> list[Formula]:
        """The conjuncts of stage ``stage``'s end-state goal (each may be a disjunction)."""
        terminal = terminal_indices(self.evaluation)
        goals, constrained = self._constraint_goals(stage, recorded)
        for i in range(len(self.compiled)):
            own = self.stage_of[i] == stage and i not in constrained
            if own or (i in terminal and self.stage_of[i] < stage):
                goals.append(self.holds(i))
        goals += self._dependency_goals(stage)
        return [g for g in goals if g != TRUE]

    def _constraint_goals(self, stage: int, recorded: Recorded) -> tuple[list[Formula], set[int]]:
        """The Same/DifferentArg goals whose latest member is of this stage, and its members."""
        props = self.evaluation.propositions
        goals: list[Formula] = []
        constrained: set[int] = set()
        for con in self.evaluation.constraints:
            if not isinstance(con, SameArgConstraint | DifferentArgConstraint):
                continue
            idx = con.args.proposition_indices
            if max(self.stage_of[i] for i in idx) != stage:
                continue
            members = []
            for pos, i in enumerate(idx):
                arg = con.args.arg_for(pos)
                past = None if self.stage_of[i] == stage else _recorded(recorded, i, arg)
                members.append(Member(self.compiled[i], props[i].function, arg, past))
            combine = same_arg if isinstance(con, SameArgConstraint) else different_arg
            goals.append(combine(members, self.ctx))
            constrained |= {i for i in idx if self.stage_of[i] == stage}
        return goals, constrained

    def _dependency_goals(self, stage: int) -> list[Formula]:
        out: list[Formula] = []
        for dep in self.evaluation.dependencies:
            if not any(self.stage_of[p] == stage for p in dep.proposition_indices):
                continue
            combine = conj if dep.dependency_mode == "all" else disj
            if dep.relation_type == "while_satisfied":
                out.append(combine(self.holds(d) for d in dep.depends_on))
            elif dep.relation_type == "after_unsatisfied":
                out.append(combine(neg(self.holds(d)) for d in dep.depends_on))
        return out


def _recorded(recorded: Recorded, i: int, arg: str) -> frozenset[str]:
    return recorded.get(i, {}).get(arg, frozenset())
