"""PARTNR's unrolling of ``number = n`` propositions, and the evaluation rules' options.

PARTNR scores a proposition with ``number = n`` as n propositions (partnr-planner
``habitat_llm/agent/env/evaluation/evaluation_functions.py:508-559``): the original, with
``number = n``, keeps its index; copies with ``number = 1, ..., n - 1`` are appended
after all the originals, in the order of the originals. Each copy is a *unit*, with its
own first satisfaction, dependencies and constraints. :func:`unroll` builds that list and
rewrites the dependencies and constraints as PARTNR's ``update_unrolled_proposition``
methods do (same file, :182-189, :272-298, :392-404, :476-482):

- a dependency that lists the original also lists each copy (:551-554);
- a TemporalConstraint gives each copy its original's ancestors (only originals are ever
  ancestors: the DAG's ancestor sets are computed before the copies exist, :382, :403);
- a TerminalSatisfaction or SameArg constraint that lists the original also lists each
  copy, with the original's argument name (:186-188, :480-481);
- a DifferentArg constraint that lists the original gets a sibling constraint with the
  copy in the original's place (:282-298), so copies of one proposition are never
  compared with each other.

:class:`EvaluationRules` holds the options that reproduce PARTNR's evident coding slips
(off by default; docs/semantics.md, "Evaluation").
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict

from cpartnr.tasks.models import (
    DifferentArgConstraint,
    Evaluation,
    SameArgConstraint,
    TemporalConstraint,
)

__all__ = ["ArgCheck", "EvaluationRules", "Gate", "Plan", "Unit", "unroll"]


class EvaluationRules(BaseModel):
    """Options that reproduce PARTNR's coding slips; by default none is on.

    Attributes:
        samearg_char_sets: Same/DifferentArg compare two handles as sets of characters
            (``set(v1) & set(v2)``; evaluation_functions.py:98-109, a string being an
            ``Iterable``): SameArg then almost never invalidates, DifferentArg almost
            always does.
        unroll_index: unrolling a ``number = n`` proposition adds the loop counter
            ``1 .. n-1`` to the dependencies that list it, instead of the copies' indices
            (``dependencies[j].proposition_indices.append(i)``, evaluation_functions.py:554).
        last_pair_result: a proposition over several handles or targets also holds when its
            count is not reached but the last listed (handle, target) pair holds, and one
            handle with one target ignores ``number`` (``set_predicate`` returns the last
            pair's result, predicate_wrappers.py:123, :136, :165-176).
        count_pairs: a proposition without ``is_same_*`` counts the satisfied (handle,
            target) pairs, not distinct handles (``set_predicate``, predicate_wrappers.py:
            126-135): with ``number = 2``, one cup next to both a book and a lamp
            satisfies ``is_next_to``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    samearg_char_sets: bool = False
    unroll_index: bool = False
    last_pair_result: bool = False
    count_pairs: bool = False


@dataclass(frozen=True, slots=True)
class Unit:
    """One unrolled proposition: the original's index, and the count it needs."""

    orig: int
    need: int


@dataclass(frozen=True, slots=True)
class Gate:
    """One dependency as plain data, over unit indices (PARTNR evaluation_functions.py:562-598).

    It reads the *evaluated* state sequence before the current update (a one-step lag,
    measures.py:115-120): a unit that was gated off counts as not satisfied there.
    """

    relation: str
    all_of: bool
    depends_on: tuple[int, ...]

    def is_open(self, last: list[bool], ever: list[bool], fell: list[bool]) -> bool:
        """Whether the gate is open, from the summaries of the earlier evaluated states.

        Args:
            last: per unit, its evaluated truth at the previous update (False: none).
            ever: per unit, whether it was evaluated true at some earlier update.
            fell: per unit, whether it went from true to false between earlier updates.
        """
        rel = self.relation
        if rel == "while_satisfied":
            events = [last[d] for d in self.depends_on]
        elif rel == "after_satisfied":
            events = [ever[d] for d in self.depends_on]
        elif rel == "after_unsatisfied":
            events = [fell[d] for d in self.depends_on]
        else:  # before_satisfied: the mode joins the negations (evaluation_functions.py:595)
            events = [not ever[d] for d in self.depends_on]
        return all(events) if self.all_of else any(events)


@dataclass(frozen=True, slots=True)
class ArgCheck:
    """A Same- or DifferentArg constraint over units: (unit, argument name) in PARTNR's order."""

    different: bool
    members: tuple[tuple[int, str], ...]


@dataclass(frozen=True)
class Plan:
    """An episode's evaluation after unrolling, as plain data over unit indices.

    Attributes:
        units: the units, originals first (unit ``i`` is proposition ``i`` for ``i < n``).
        gates: per unit, the dependencies that must all be open for it to be checked.
        temporal: per TemporalConstraint, unit -> the units of its ancestors.
        terminal: per TerminalSatisfactionConstraint, the units it lists.
        arg_checks: the Same/DifferentArg constraints, DifferentArg siblings included.
        watched: per unit, the argument names an arg check reads.
    """

    units: tuple[Unit, ...]
    gates: tuple[tuple[Gate, ...], ...]
    temporal: tuple[dict[int, frozenset[int]], ...]
    terminal: tuple[tuple[int, ...], ...]
    arg_checks: tuple[ArgCheck, ...]
    watched: dict[int, tuple[str, ...]]


def _ancestors(edges: list[tuple[int, int]]) -> dict[int, frozenset[int]]:
    """Every node of the DAG -> its ancestors (networkx ``ancestors``, :382)."""
    parents: dict[int, set[int]] = {}
    for a, b in edges:
        parents.setdefault(b, set()).add(a)
        parents.setdefault(a, set())
    out: dict[int, frozenset[int]] = {}

    def visit(node: int) -> frozenset[int]:
        if node not in out:
            found: set[int] = set()
            for p in parents[node]:
                found |= {p} | visit(p)
            out[node] = frozenset(found)
        return out[node]

    for node in parents:
        visit(node)
    return out


def unroll(evaluation: Evaluation, rules: EvaluationRules | None = None) -> Plan:
    """Unroll the ``number = n`` propositions and rewrite dependencies and constraints."""
    rules = rules or EvaluationRules()
    props = evaluation.propositions
    units = [Unit(i, p.args.number) for i, p in enumerate(props)]
    deps = [list(d.proposition_indices) for d in evaluation.dependencies]
    temporal: list[dict[int, frozenset[int]]] = []
    terminal: list[list[int]] = []
    # Same/Different: [different, indices, {index: arg name}] (PARTNR keys names by index).
    args: list[tuple[bool, list[int], dict[int, str]]] = []
    for con in evaluation.constraints:
        if isinstance(con, TemporalConstraint):
            temporal.append(_ancestors([tuple(e) for e in con.args.dag_edges]))  # type: ignore[misc]
        elif isinstance(con, SameArgConstraint | DifferentArgConstraint):
            listed = list(con.args.proposition_indices)
            names = {i: con.args.arg_for(pos) for pos, i in enumerate(listed)}
            args.append((isinstance(con, DifferentArgConstraint), listed, names))
        else:
            terminal.append(list(con.args.proposition_indices))
    for p, prop in enumerate(props):
        for k in range(1, prop.args.number):
            units.append(Unit(p, k))
            new = len(units) - 1
            for dag in temporal:
                if p in dag:
                    dag[new] = dag[p]
            for listed_t in terminal:
                if p in listed_t:
                    listed_t.append(new)
            _unroll_args(args, p, new)
            for listed_d in deps:
                if p in listed_d:
                    listed_d.append(k if rules.unroll_index else new)
    return _plan(evaluation, units, deps, temporal, terminal, args)


def _unroll_args(args: list[tuple[bool, list[int], dict[int, str]]], p: int, new: int) -> None:
    """SameArg lists the copy too; DifferentArg gets a sibling with the copy for ``p``."""
    for j in range(len(args)):  # siblings added now are not revisited for this copy
        different, listed, names = args[j]
        if p not in listed:
            continue
        if not different:
            listed.append(new)
            names[new] = names[p]
            continue
        sibling = [new] + [i for i in listed if i != p]
        sibling_names = {i: names[i] for i in listed if i != p}
        sibling_names[new] = names[p]
        args.append((True, sibling, sibling_names))


def _plan(
    evaluation: Evaluation,
    units: list[Unit],
    deps: list[list[int]],
    temporal: list[dict[int, frozenset[int]]],
    terminal: list[list[int]],
    args: list[tuple[bool, list[int], dict[int, str]]],
) -> Plan:
    gates: list[list[Gate]] = [[] for _ in units]
    for dep, listed in zip(evaluation.dependencies, deps, strict=True):
        gate = Gate(dep.relation_type, dep.dependency_mode == "all", tuple(dep.depends_on))
        for u in dict.fromkeys(listed):
            if u < len(units):  # PARTNR ignores an index past the list (a set discard)
                gates[u].append(gate)
    checks = tuple(
        ArgCheck(different, tuple((u, names[u]) for u in listed))
        for different, listed, names in args
    )
    watched: dict[int, set[str]] = {}
    for check in checks:
        for u, name in check.members:
            watched.setdefault(u, set()).add(name)
    return Plan(
        units=tuple(units),
        gates=tuple(tuple(g) for g in gates),
        temporal=tuple(temporal),
        terminal=tuple(tuple(t) for t in terminal),
        arg_checks=checks,
        watched={u: tuple(sorted(n)) for u, n in sorted(watched.items())},
    )
