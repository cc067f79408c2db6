"""The planners behind the oracle, through unified-planning, quiet and time-limited.

- ``fast-downward`` (default): Fast Downward's ``lama-first`` (satisficing), or with
  ``search="lmcut"`` an optimal A* search with the LM-cut heuristic.
- ``pyperplan``: the pure-Python fallback. It knows neither action costs, negative or
  disjunctive conditions nor quantified effects, so the problem is first compiled with
  unified-planning's removers and its plans are shortest in actions, not in steps.

Every run returns a :class:`PlannerRun` with a :class:`PlanStatus`; a plan exists exactly
when the status is ``SOLVED``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Literal

from cpartnr.errors import UnknownNameError
from cpartnr.planning.compile import GOAL_ACTION_PREFIX
from cpartnr.planning.steps import PlanStep

PLANNERS = ("fast-downward", "pyperplan")
SEARCHES = {"lama-first": None, "lmcut": "astar(lmcut())"}
"""Search name -> Fast Downward search config (None: the alias of the same name)."""


class PlanStatus(StrEnum):
    """How a solve ended."""

    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    ERROR = "error"


@dataclass(frozen=True)
class PlannerSettings:
    """Which planner and search, and the time limit of one episode (all stages)."""

    planner: Literal["fast-downward", "pyperplan"] = "fast-downward"
    search: Literal["lama-first", "lmcut"] = "lama-first"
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
        """Whether plans are cost-optimal (per stage)."""
        return self.planner == "fast-downward" and self.search == "lmcut"

    def key(self) -> dict[str, object]:
        """What of the settings changes a result (part of the cache key)."""
        return {"planner": self.planner, "search": self.search, "time_limit": self.time_limit}


@dataclass(frozen=True)
class PlannerRun:
    """One planner call: status, the plan's steps (goal actions dropped), wall time, reason."""

    status: PlanStatus
    steps: tuple[PlanStep, ...]
    seconds: float
    reason: str = ""


def run_planner(problem: Any, settings: PlannerSettings, timeout: float) -> PlannerRun:
    """Solve one problem within ``timeout`` seconds."""
    import unified_planning.shortcuts as up
    from unified_planning.engines import PlanGenerationResultStatus as S

    up.get_environment().credits_stream = None
    start = time.perf_counter()
    if timeout <= 0:
        return PlannerRun(PlanStatus.TIMEOUT, (), 0.0, "no time left")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if settings.planner == "pyperplan":
                status, plan = _pyperplan(problem, timeout)
            else:
                status, plan = _fast_downward(problem, settings, timeout)
    except Exception as exc:  # the planner crashed or rejected the problem
        return PlannerRun(PlanStatus.ERROR, (), time.perf_counter() - start, _reason(exc))
    seconds = time.perf_counter() - start
    if status in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY) and plan is not None:
        return PlannerRun(PlanStatus.SOLVED, _steps(plan), seconds)
    if status in (S.UNSOLVABLE_PROVEN, S.UNSOLVABLE_INCOMPLETELY):
        return PlannerRun(PlanStatus.UNSOLVABLE, (), seconds, "the planner proved no plan exists")
    if status == S.TIMEOUT:
        return PlannerRun(PlanStatus.TIMEOUT, (), seconds, f"no plan within {timeout:.1f} s")
    return PlannerRun(PlanStatus.ERROR, (), seconds, f"planner status {status.name}")


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


def _fast_downward(problem: Any, settings: PlannerSettings, timeout: float) -> tuple[Any, Any]:
    import unified_planning.shortcuts as up

    config = SEARCHES[settings.search]
    params: dict[str, str] = {"fast_downward_search_time_limit": f"{max(int(timeout), 1)}s"}
    if config is None:
        params["fast_downward_alias"] = settings.search
    else:
        params["fast_downward_search_config"] = config
    with up.OneshotPlanner(name="fast-downward", params=params) as planner:
        result = planner.solve(problem, timeout=timeout + 5.0)
    return result.status, result.plan


def _pyperplan(problem: Any, timeout: float) -> tuple[Any, Any]:
    import unified_planning.shortcuts as up
    from unified_planning.engines import CompilationKind

    kinds = (
        CompilationKind.QUANTIFIERS_REMOVING,
        CompilationKind.DISJUNCTIVE_CONDITIONS_REMOVING,
        CompilationKind.NEGATIVE_CONDITIONS_REMOVING,
    )
    plain = problem.clone()
    plain.clear_quality_metrics()
    results = []
    current = plain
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
    return result.status, plan


def _steps(plan: Any) -> tuple[PlanStep, ...]:
    out: list[PlanStep] = []
    for ai in plan.actions:
        name = ai.action.name
        if name.startswith(GOAL_ACTION_PREFIX):
            continue
        out.append(PlanStep(name, tuple(str(p.object().name) for p in ai.actual_parameters)))
    return tuple(out)
