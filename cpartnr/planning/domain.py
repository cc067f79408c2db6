"""The oracle's PDDL domain (``domains/cpartnr.pddl``), read once into unified-planning.

The file is the single source of the skills' model: unified-planning's PDDL reader turns
it into fluents and actions, and the ``(increase (total-cost) ...)`` effects into an
action-cost metric. Each problem starts from :meth:`DomainModel.new_problem`. Reading the
file costs about a second the first time in a process (the reader builds its grammar), so
:func:`load_domain` keeps one model per file version.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.paths import domains_dir

if TYPE_CHECKING:
    from unified_planning.model import Fluent, InstantaneousAction, Problem, Type

DOMAIN_FILE = "cpartnr.pddl"
_METRIC_PROBLEM = """(define (problem metric-only) (:domain cpartnr)
  (:init (= (total-cost) 0)) (:goal (and)) (:metric minimize (total-cost)))"""
"""A problem with nothing but the metric, so the reader turns total-cost into action costs."""


def domain_path() -> Path:
    """The default domain file."""
    return domains_dir() / DOMAIN_FILE


@dataclass(frozen=True)
class ActionSchema:
    """An action's name, parameter names and parameter types, as the domain declares them."""

    name: str
    params: tuple[str, ...]
    types: tuple[str, ...]


class DomainModel:
    """The domain as unified-planning objects: types, fluents, actions and their costs.

    Attributes:
        path: the domain file.
        text: its text (part of every cache key).
        checksum: sha256 of the text.
        schemas: action name -> :class:`ActionSchema`.
        costs: action name -> its constant cost in steps (``navigate`` is absent: its cost
            is the static function ``nav-cost``).
    """

    def __init__(self, path: Path | None = None) -> None:
        from unified_planning.io import PDDLReader
        from unified_planning.shortcuts import IntType

        self.path = path or domain_path()
        self.text = self.path.read_text(encoding="utf-8")
        self.checksum = hashlib.sha256(self.text.encode()).hexdigest()
        with warnings.catch_warnings():
            # The reader uses pyparsing names that newer pyparsing calls deprecated.
            warnings.simplefilter("ignore", DeprecationWarning)
            base = PDDLReader().parse_problem_string(self.text, _METRIC_PROBLEM)
        self.types: dict[str, Type] = {t.name: t for t in base.user_types}
        self.actions: tuple[InstantaneousAction, ...] = tuple(base.actions)
        self.fluents: dict[str, Fluent] = {}
        for fluent in base.fluents:
            if fluent.name == "total-cost":
                continue
            if fluent.name == "nav-cost":
                # Steps are whole numbers: an int fluent keeps the metric integral for FD.
                fluent = _retyped(fluent, IntType(0))
            self.fluents[fluent.name] = fluent
        metric = base.quality_metrics[0]
        self.costs: dict[str, int] = {}
        for action in self.actions:
            cost = metric.costs[action]
            if cost.is_constant():
                self.costs[action.name] = int(cost.constant_value())
        self.schemas = {
            a.name: ActionSchema(
                a.name,
                tuple(p.name for p in a.parameters),
                tuple(p.type.name for p in a.parameters),
            )
            for a in self.actions
        }

    def new_problem(
        self, name: str, goal_fluents: tuple[Fluent, ...] = (), with_costs: bool = True
    ) -> Problem:
        """An empty problem with the domain's fluents, actions and cost metric.

        Args:
            name: the problem's name.
            goal_fluents: extra boolean fluents that every domain action makes false (the
                solver's goal atoms: see :func:`~cpartnr.planning.compile.build_problem`);
                the actions are then copies, so the model itself never changes.
            with_costs: False leaves out ``nav-cost`` and the metric (for planners that
                know no action costs).
        """
        from unified_planning.model import Problem
        from unified_planning.model.metrics import MinimizeActionCosts
        from unified_planning.shortcuts import Int

        problem: Problem = Problem(name)
        for fluent in self.fluents.values():
            if fluent.type.is_bool_type():
                problem.add_fluent(fluent, default_initial_value=False)
            elif with_costs:
                problem.add_fluent(fluent)
        for fluent in goal_fluents:
            problem.add_fluent(fluent, default_initial_value=False)
        actions = self.actions
        if goal_fluents:
            actions = tuple(a.clone() for a in self.actions)
            for action in actions:
                for fluent in goal_fluents:
                    action.add_effect(fluent, False)
        problem.add_actions(actions)
        if not with_costs:
            return problem
        nav_cost = self.fluents["nav-cost"]
        costs = {}
        for action in actions:
            if action.name in self.costs:
                costs[action] = Int(self.costs[action.name])
            else:
                costs[action] = nav_cost(*action.parameters[1:3])
        problem.add_quality_metric(MinimizeActionCosts(costs))
        return problem


def _retyped(fluent: Fluent, value_type: Type) -> Fluent:
    from unified_planning.model import Fluent

    retyped: Fluent = Fluent(fluent.name, value_type, fluent.signature)
    return retyped


@lru_cache(maxsize=4)
def _cached(path: str, mtime_ns: int) -> DomainModel:
    return DomainModel(Path(path))


def load_domain(path: Path | None = None) -> DomainModel:
    """The domain model of a file, read once per process and file version."""
    p = (path or domain_path()).resolve()
    return _cached(str(p), p.stat().st_mtime_ns)
