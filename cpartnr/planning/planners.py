"""The planners behind the oracle, through unified-planning, quiet and time-limited.

- ``fast-downward`` (default): Fast Downward's ``lama-first`` (satisficing), ``wastar``
  (weighted A* on the real costs), or ``lmcut`` (optimal A* with the LM-cut heuristic).
- ``pyperplan``: the pure-Python fallback. It knows neither action costs, negative or
  disjunctive conditions nor quantified effects, so the problem is first compiled with
  unified-planning's removers and its plans are shortest in actions, not in steps.

Every run returns a :class:`PlannerRun` with a :class:`PlanStatus`; a plan exists exactly
when the status is ``SOLVED``. The status says no more than the planner knows, as
unified-planning's ``PlanGenerationResultStatus`` does: a plan is *optimal* only from a
search that guarantees it (``lmcut``: A* with an admissible heuristic), a search that
ends without a plan has *proved* there is none only if it is complete (Fast Downward's
exit codes 10 and 11, or a complete search that ends without a plan), and an incomplete
search that gives up leaves the task *unsolved*. Fast Downward's exit codes are mapped as
``up_fast_downward`` maps them (fast-downward.org/ExitCodes).
"""

from __future__ import annotations

import contextlib
import importlib.resources
import io
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, Literal

from cpartnr.errors import UnknownNameError
from cpartnr.planning.compile import GOAL_ACTION_PREFIX
from cpartnr.planning.steps import PlanStep

PLANNERS = ("fast-downward", "pyperplan")
SEARCHES = {
    "lama-first": (
        "let(hlm,eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),"
        "pref=false),cost_type=one),let(hff,eval_modify_costs(ff(),cost_type=one),"
        "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
    ),
    "wastar": (
        "let(hff,eval_modify_costs(ff(),cost_type=plusone),eager_wastar([hff],preferred=[hff],w=2))"
    ),
    "lmcut": "astar(lmcut())",
}
WASTAR_CAP = 10.0
CHAINS: dict[str, tuple[tuple[str, float | None], ...]] = {
    "wastar": (("wastar", WASTAR_CAP), ("lama-first", None)),
}
"""Searches that hand over to another when they give up: (search, seconds cap or None)."""
"""Search name -> Fast Downward search configuration.

``lama-first`` is the driver's alias of that name: greedy, and blind to action costs.
``wastar`` is weighted A* (w = 2) on the FF heuristic with the real costs: its plans are
much cheaper, but on a few episodes it wanders, so after 10 s it hands over to
``lama-first``. ``lmcut`` is A* with LM-cut: optimal, but slow on episodes with many
objects."""


OPTIMAL_SEARCHES = frozenset({"lmcut"})
"""Fast Downward searches whose plans are cost-optimal and whose failures are proofs."""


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
        optimal = status == S.SOLVED_OPTIMALLY
        return PlannerRun(PlanStatus.SOLVED, _steps(plan), seconds, optimal=optimal)
    if status == S.UNSOLVABLE_PROVEN:
        return PlannerRun(PlanStatus.UNSOLVABLE, (), seconds, "the planner proved no plan exists")
    if status == S.UNSOLVABLE_INCOMPLETELY:
        reason = "the search ended without a plan; it is incomplete, so one may exist"
        return PlannerRun(PlanStatus.UNSOLVED, (), seconds, reason)
    if status == S.TIMEOUT:
        return PlannerRun(PlanStatus.TIMEOUT, (), seconds, f"no plan within {timeout:.1f} s")
    return PlannerRun(PlanStatus.ERROR, (), seconds, f"planner status {status.name}")


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


def _fast_downward(problem: Any, settings: PlannerSettings, timeout: float) -> tuple[Any, Any]:
    """Translate in this process, then run Fast Downward's search binary in a private folder.

    The translator is Fast Downward's own Python package, called in-process: it saves two
    interpreter start-ups per solve (the driver's and the translator's), most of a small
    task's solve time. The search runs in a temporary folder, so two solves at once never
    share a file. A search that gives up (time cap, error) hands over to the next one of
    its chain (:data:`CHAINS`); one that ended its search without a plan (proven or
    not) does not.
    """
    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.io import PDDLWriter

    writer = PDDLWriter(problem)
    deadline = time.perf_counter() + timeout
    status: Any = S.INTERNAL_ERROR
    with tempfile.TemporaryDirectory(prefix="cpartnr-fd-") as tmp:
        folder = Path(tmp)
        (folder / "domain.pddl").write_text(writer.get_domain(), encoding="utf-8")
        (folder / "problem.pddl").write_text(writer.get_problem(), encoding="utf-8")
        _translate(folder)
        for search, cap in CHAINS.get(settings.search, ((settings.search, None),)):
            left = deadline - time.perf_counter()
            optimal = search in OPTIMAL_SEARCHES
            status, plan_text = _search(folder, SEARCHES[search], min(left, cap or left), optimal)
            if plan_text is not None:
                return status, _read_plan(plan_text, writer)
            if status in (S.UNSOLVABLE_PROVEN, S.UNSOLVABLE_INCOMPLETELY):
                break
    return status, None


def _search(folder: Path, config: str, timeout: float, optimal: bool) -> tuple[Any, str | None]:
    """One run of the search binary on ``folder/output.sas``: (status, plan text or None).

    ``optimal``: the configuration is an optimal (and complete) search.
    """
    from unified_planning.engines import PlanGenerationResultStatus as S

    if timeout <= 0:
        return S.TIMEOUT, None
    plan_file = folder / "plan"
    plan_file.unlink(missing_ok=True)
    cmd = [str(_search_binary()), "--search", config, "--internal-plan-file", "plan"]
    try:
        with (folder / "output.sas").open(encoding="utf-8") as sas:
            proc = subprocess.run(
                cmd, cwd=folder, stdin=sas, capture_output=True, text=True, timeout=timeout
            )
    except subprocess.TimeoutExpired:
        return S.TIMEOUT, None
    solved = proc.returncode in (0, 1, 2, 3) and plan_file.exists()
    if solved:
        return (S.SOLVED_OPTIMALLY if optimal else S.SOLVED_SATISFICING), plan_file.read_text()
    return exit_status(proc.returncode, optimal), None


def _translate(folder: Path) -> None:
    """Fast Downward's translator on ``folder``'s PDDL files, writing ``output.sas`` there."""
    from fast_downward.translate import main, options  # type: ignore[import-untyped]

    args = [str(folder / "domain.pddl"), str(folder / "problem.pddl")]
    options.set_options([*args, "--sas-file", str(folder / "output.sas")])
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            main.main()
    except SystemExit as exc:  # the translator gives up by exiting; that is not ours to do
        raise RuntimeError(f"the translator exited with code {exc.code}") from None


def _search_binary() -> Path:
    root = Path(str(importlib.resources.files("up_fast_downward")))
    return root / "downward" / "builds" / "release" / "bin" / "downward"


def exit_status(code: int, optimal: bool) -> Any:
    """Fast Downward's exit code of a run that left no plan, as a planner status.

    As ``up_fast_downward``'s ``_result_status``: 10 (translator) and 11 (search) prove
    the task unsolvable; 12 and 13 end an incomplete search; a run that "succeeds" without
    a plan proves nothing unless the search is complete (``optimal``); 21 and 23 are out
    of time, 20, 22, 24 out of memory, 34 an unsupported problem, anything else an error.
    """
    from unified_planning.engines import PlanGenerationResultStatus as S

    if code in (0, 1, 2, 3):
        return S.UNSOLVABLE_PROVEN if optimal else S.UNSOLVABLE_INCOMPLETELY
    if code in (10, 11):
        return S.UNSOLVABLE_PROVEN
    if code in (12, 13):
        return S.UNSOLVABLE_INCOMPLETELY
    if code == 34:
        return S.UNSUPPORTED_PROBLEM
    if code in (21, 23):
        return S.TIMEOUT
    if code in (20, 22, 24):
        return S.MEMOUT
    return S.INTERNAL_ERROR


def _read_plan(text: str, writer: Any) -> Any:
    """The plan file's ``(action arg ...)`` lines as a unified-planning plan."""
    from unified_planning.plans import ActionInstance, SequentialPlan

    actions = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("("):
            continue
        name, *args = line.strip("()").split()
        action = writer.get_item_named(name)
        actions.append(ActionInstance(action, tuple(writer.get_item_named(a) for a in args)))
    return SequentialPlan(actions)


def _pyperplan(problem: Any, timeout: float) -> tuple[Any, Any]:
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
    return result.status, plan


def _steps(plan: Any) -> tuple[PlanStep, ...]:
    out: list[PlanStep] = []
    for ai in plan.actions:
        name = ai.action.name
        if name.startswith(GOAL_ACTION_PREFIX):
            continue
        out.append(PlanStep(name, tuple(str(p.object().name) for p in ai.actual_parameters)))
    return tuple(out)
