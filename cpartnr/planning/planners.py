"""The planners behind the oracle, through unified-planning, quiet and time-limited.

- ``fast-downward`` (default): Fast Downward's ``lama-first`` (satisficing), ``wastar``
  (weighted A* on the real costs), or ``lmcut`` (optimal A* with the LM-cut heuristic),
  run by cpartnr's engine in unified-planning's factory (:mod:`cpartnr.planning.engine`).
- ``pyperplan``: the pure-Python fallback. It knows neither action costs, negative or
  disjunctive conditions nor quantified effects, so the problem is first compiled with
  unified-planning's removers and its plans are shortest in actions, not in steps.

Every run returns a :class:`PlannerRun` with a :class:`PlanStatus`; a plan exists exactly
when the status is ``SOLVED``. The status says no more than the planner knows, as
unified-planning's ``PlanGenerationResultStatus`` does: a plan is *optimal* only from a
search that guarantees it (``lmcut``: A* with an admissible heuristic), a search that
ends without a plan has *proved* there is none only if it is complete (Fast Downward's
exit codes 10 and 11, or a complete search that ends without a plan), and an incomplete
search that gives up leaves the task *unsolved*. The engine maps Fast Downward's exit codes
as ``up_fast_downward`` does (:func:`cpartnr.planning.engine.exit_status`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from enum import StrEnum
from functools import cache
from typing import TYPE_CHECKING, Literal

from cpartnr.errors import UnknownNameError
from cpartnr.planning.compile import GOAL_ACTION_PREFIX
from cpartnr.planning.searches import CHAINS, OPTIMAL_SEARCHES, SEARCHES
from cpartnr.planning.steps import PlanStep

if TYPE_CHECKING:
    from unified_planning.engines import (
        Engine,
        LogMessage,
        PlanGenerationResultStatus,
    )
    from unified_planning.model import Problem
    from unified_planning.plans import SequentialPlan

PLANNERS = ("fast-downward", "pyperplan")


class PlanStatus(StrEnum):
    """How a solve ended.

    ``SOLVED``: a plan (satisficing or optimal: see :attr:`PlannerRun.optimal`).
    ``UNSOLVABLE``: proven: no plan exists. ``UNSOLVED``: the search ended without a plan
    but is incomplete, so one may exist. ``TIMEOUT``: no answer in time. ``ERROR``: the
    planner failed (crash, memory, a problem it does not support) or the plan was wrong.
    """

    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    UNSOLVED = "unsolved"
    TIMEOUT = "timeout"
    ERROR = "error"

    @property
    def proven(self) -> bool:
        """Whether the answer is final (solved, or proven unsolvable): worth caching."""
        return self in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE)


@dataclass(frozen=True)
class PlannerSettings:
    """Which planner and search, and the time limit of one episode (all stages)."""

    planner: Literal["fast-downward", "pyperplan"] = "fast-downward"
    search: Literal["lama-first", "wastar", "lmcut"] = "lama-first"
    time_limit: float = 60.0

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise UnknownNameError(
                f"unknown planner {self.planner!r}; known planners: {', '.join(PLANNERS)}"
            )
        if self.search not in SEARCHES:
            raise UnknownNameError(
                f"unknown search {self.search!r}; known searches: {', '.join(SEARCHES)}"
            )

    @property
    def optimal(self) -> bool:
        """Whether plans are cost-optimal (per stage) and failures proofs."""
        return self.planner == "fast-downward" and self.search in OPTIMAL_SEARCHES

    def key(self) -> dict[str, object]:
        """What of the settings changes a result (part of the cache key).

        Only final results are cached; an optimal search's final result is the same
        whatever time it was given (a proven plan, or a proof that there is none), so its
        key has no time limit: ``oracle --search lmcut`` with any limit fills the cache
        that every later oracle run reads (:func:`cpartnr.planning.solve.cached_result`).
        """
        if self.optimal:
            return {"planner": self.planner, "search": self.search}
        return {"planner": self.planner, "search": self.search, "time_limit": self.time_limit}


@dataclass(frozen=True)
class PlannerRun:
    """One planner call: status, the plan's steps (goal actions dropped), wall time, reason.

    ``optimal`` is True only for a plan of a search that guarantees optimality.
    """

    status: PlanStatus
    steps: tuple[PlanStep, ...]
    seconds: float
    reason: str = ""
    optimal: bool = False

    def __post_init__(self) -> None:
        if self.status != PlanStatus.SOLVED and (self.steps or self.optimal):
            raise ValueError(f"a {self.status.value} planner run carries no plan")


def plan_status(status: str, optimal: bool, stages: int = 1) -> str | None:
    """How good the plan is proven to be, or None (not solved).

    ``optimal``: its total cost is proven optimal in the PDDL model (an admissible search,
    one stage); ``optimal per stage``: each stage's is (a staged plan is not a global
    optimum); ``best found``: no proof (a satisficing search).
    """
    if status != "solved":
        return None
    if not optimal:
        return "best found"
    return "optimal" if stages <= 1 else "optimal per stage"


def objective(planner: str, search: str) -> str:
    """What the search minimised: ``total_cost`` (both agents' steps summed) or ``none``.

    ``lama-first`` ignores costs; ``wastar`` and ``lmcut`` search on the summed steps of
    both agents' actions (``lmcut`` optimally, per stage); pyperplan counts actions.
    """
    if planner == "pyperplan":
        return "actions"
    return "none" if search == "lama-first" else "total_cost"


def run_planner(problem: Problem, settings: PlannerSettings, timeout: float) -> PlannerRun:
    """Solve one problem within ``timeout`` seconds, with an engine of unified-planning's factory.

    Fast Downward is cpartnr's registered engine (:mod:`cpartnr.planning.engine`), one per
    process and search, asked for by name; pyperplan is unified-planning's ``pyperplan``.
    """
    from unified_planning.engines import LogLevel
    from unified_planning.engines import PlanGenerationResultStatus as S

    start = time.perf_counter()
    if timeout <= 0:
        return PlannerRun(PlanStatus.TIMEOUT, (), 0.0, "no time left")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if settings.planner == "pyperplan":
                status, plan, logs = _pyperplan(problem, timeout)
            else:
                result = _fast_downward(_chain(settings.search), settings.optimal).solve(
                    problem, timeout=timeout
                )
                status, plan, logs = result.status, result.plan, result.log_messages
    except Exception as exc:  # the planner crashed or rejected the problem
        return PlannerRun(PlanStatus.ERROR, (), time.perf_counter() - start, _reason(exc))
    seconds = time.perf_counter() - start
    if status in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY) and plan is not None:
        optimal = status == S.SOLVED_OPTIMALLY
        return PlannerRun(PlanStatus.SOLVED, _steps(plan), seconds, optimal=optimal)
    if status == S.UNSOLVABLE_PROVEN:
        return PlannerRun(PlanStatus.UNSOLVABLE, (), seconds, "the planner proved no plan exists")
    if status == S.UNSOLVABLE_INCOMPLETELY:
        reason = "the search ended without a plan; it is incomplete, so one may exist"
        return PlannerRun(PlanStatus.UNSOLVED, (), seconds, reason)
    if status == S.TIMEOUT:
        return PlannerRun(PlanStatus.TIMEOUT, (), seconds, f"no plan within {timeout:.1f} s")
    errors = [m.message for m in logs or () if m.level == LogLevel.ERROR]
    return PlannerRun(
        PlanStatus.ERROR, (), seconds, "; ".join([f"planner status {status.name}", *errors])
    )


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


def _chain(search: str) -> tuple[tuple[str, float | None], ...]:
    """A search's configurations in the order they are tried, with their caps."""
    return tuple((SEARCHES[s], cap) for s, cap in CHAINS.get(search, ((search, None),)))


@cache
def _fast_downward(searches: tuple[tuple[str, float | None], ...], optimal: bool) -> Engine:
    """The Fast Downward engine for these searches, from unified-planning's factory.

    One per process and chain: an engine holds no state between solves. Its problem-kind
    check is skipped: :func:`cpartnr.planning.compile.build_problem` makes problems of its
    supported kind only (a test checks), and the check walks the whole problem per stage.
    """
    import unified_planning.shortcuts as up

    from cpartnr.planning.engine import ENGINE, OPTIMAL_ENGINE, register

    up.get_environment().credits_stream = None
    register()
    name = OPTIMAL_ENGINE if optimal else ENGINE
    planner: Engine = up.OneshotPlanner(name=name, params={"searches": searches})
    planner.skip_checks = True
    return planner


def _pyperplan(
    problem: Problem, timeout: float
) -> tuple[PlanGenerationResultStatus, SequentialPlan | None, list[LogMessage] | None]:
    import unified_planning.shortcuts as up
    from unified_planning.engines import CompilationKind

    kinds = (
        CompilationKind.QUANTIFIERS_REMOVING,
        CompilationKind.DISJUNCTIVE_CONDITIONS_REMOVING,
        CompilationKind.NEGATIVE_CONDITIONS_REMOVING,
    )
    results = []
    current = problem
    for kind in kinds:
        with up.Compiler(problem_kind=current.kind, compilation_kind=kind) as compiler:
            res = compiler.compile(current, kind)
        results.append(res)
        current = res.problem
    with up.OneshotPlanner(name="pyperplan") as planner:
        result = planner.solve(current, timeout=timeout)
    plan = result.plan
    if plan is not None:
        for res in reversed(results):
            plan = plan.replace_action_instances(res.map_back_action_instance)
    return result.status, plan, result.log_messages


def _steps(plan: SequentialPlan) -> tuple[PlanStep, ...]:
    out: list[PlanStep] = []
    for ai in plan.actions:
        name = ai.action.name
        if name.startswith(GOAL_ACTION_PREFIX):
            continue
        out.append(PlanStep(name, tuple(str(p.object().name) for p in ai.actual_parameters)))
    return tuple(out)
