"""A stage's problem as a PDDL file, written with the ``pddl`` package.

The same objects, initial state, walking times and goal the solver gets, as a standard
PDDL problem for ``domains/cpartnr.pddl`` (the solver's own extra goal actions are not
part of it: the goal stays one formula, its disjunctions written as negated
conjunctions). Built against the parsed domain, so the ``pddl`` package checks every
object type and predicate against the domain file.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.planning.compile import AGENTS, CompiledTask, start_name
from cpartnr.planning.formula import And, Atom, Formula, Not
from cpartnr.planning.steps import walk_steps

if TYPE_CHECKING:
    from pddl.core import Domain, Problem
    from pddl.logic import Constant
    from pddl.logic.base import Formula as PDDLFormula


def read_domain(path: Path) -> Domain:
    """The domain file parsed by the ``pddl`` package."""
    import pddl

    domain: Domain = pddl.parse_domain(path)
    return domain


def pddl_problem(
    domain: Domain, task: CompiledTask, facts: list[Atom], goals: list[Formula], name: str
) -> Problem:
    """The ``pddl.core.Problem`` of one stage."""
    from pddl.core import Problem
    from pddl.logic import Constant
    from pddl.logic.functions import EqualTo, Metric, NumericFunction, NumericValue

    objects = {a: Constant(a, "agent") for a in AGENTS}
    objects.update({start_name(a): Constant(start_name(a), "start") for a in AGENTS})
    objects.update({f: Constant(f, "furniture") for f in task.furniture})
    objects.update({o: Constant(o, "item") for o in task.items})
    init: list[PDDLFormula] = [_formula(f, objects) for f in facts]
    walks = dict(task.nav.cost)
    walks.update({(f, f): walk_steps(0.0) for f in task.furniture})
    for (a, b), steps in sorted(walks.items()):
        cost = NumericFunction("nav-cost", objects[a], objects[b])
        init.append(EqualTo(cost, NumericValue(steps)))
    init.append(EqualTo(NumericFunction("total-cost"), NumericValue(0)))
    problem: Problem = Problem(
        name,
        domain=domain,
        # Written out, so that the problem file parses on its own too.
        requirements=domain.requirements,
        objects=list(objects.values()),
        init=init,
        goal=_formula(And(tuple(goals)), objects),
        metric=Metric(NumericFunction("total-cost"), Metric.MINIMIZE),
    )
    return problem


def problem_text(problem: Problem) -> str:
    """The PDDL text of a problem."""
    from pddl.formatter import problem_to_string

    text: str = problem_to_string(problem)
    return text


def _formula(f: Formula, objects: dict[str, Constant]) -> PDDLFormula:
    from pddl.logic import Predicate
    from pddl.logic import base as logic

    if isinstance(f, Atom):
        return Predicate(f.predicate, *(objects[a] for a in f.args))
    if isinstance(f, Not):
        return logic.Not(_formula(f.arg, objects))
    parts = [_formula(p, objects) for p in f.args]
    if isinstance(f, And):
        return logic.And(*parts)
    # (or a b) written as (not (and (not a) (not b))): the pddl package's problem parser
    # (0.5.1) refuses `or` in a goal (AI-Planning/pddl#137); both mean the same.
    return logic.Not(logic.And(*(logic.Not(p) for p in parts)))
