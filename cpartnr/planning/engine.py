"""cpartnr's Fast Downward as a unified-planning ``OneshotPlanner`` engine, in its factory.

:func:`register` adds two engines to unified-planning's engine factory (once per
environment), so the oracle asks for its planner as any unified-planning user does,
``OneshotPlanner(name=ENGINE, params={"searches": ...})``:

- ``cpartnr-fast-downward`` (:class:`FastDownwardEngine`): satisficing searches. A plan
  is ``SOLVED_SATISFICING``; a search that ends without a plan proves nothing
  (``UNSOLVABLE_INCOMPLETELY``) unless Fast Downward says it proved it (exit codes 10, 11).
- ``cpartnr-fast-downward-opt`` (:class:`OptimalFastDownwardEngine`): optimal and complete
  searches (A* with an admissible heuristic): a plan is ``SOLVED_OPTIMALLY`` and a search
  that ends without one has proved there is none (``UNSOLVABLE_PROVEN``).

The ``searches`` parameter is a sequence of ``(configuration, cap)``: Fast Downward search
configurations tried in turn, each for at most ``cap`` seconds (None: all the time left).
The next one runs only if the one before gave up (its cap, memory, a crash), never after
a search that ended without a plan. ``solve(problem, timeout=...)`` bounds them all.

A solve writes the problem with unified-planning's ``PDDLWriter``, translates it with Fast
Downward's translator package in this process (from the PDDL text, never through files
or per-call options), and runs only the search binary, in a private temporary folder
(so two solves at once never share a file). The binary is the one Fast Downward's own
driver, shipped in ``up_fast_downward``, runs (:func:`search_binary`). Exit codes are
read as ``up_fast_downward`` reads them (fast-downward.org/ExitCodes, :func:`exit_status`).

Why not ``up_fast_downward``'s own engine: it runs the driver, which runs the translator,
each in a new interpreter, per solve; on the oracle's val sample that is about three
times slower (docs/architecture.md, "The oracle's planner").
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import IO, TYPE_CHECKING

from unified_planning.engines import (
    Credits,
    Engine,
    LogLevel,
    LogMessage,
    OptimalityGuarantee,
    PlanGenerationResult,
)
from unified_planning.engines import PlanGenerationResultStatus as Status
from unified_planning.engines.mixins import OneshotPlannerMixin
from unified_planning.model import ProblemKind

from cpartnr.planning.searches import SEARCHES

if TYPE_CHECKING:
    from unified_planning.environment import Environment
    from unified_planning.io import PDDLWriter
    from unified_planning.model import Problem
    from unified_planning.model.state import State
    from unified_planning.plans import SequentialPlan

ENGINE = "cpartnr-fast-downward"
"""The factory name of :class:`FastDownwardEngine`."""
OPTIMAL_ENGINE = "cpartnr-fast-downward-opt"
"""The factory name of :class:`OptimalFastDownwardEngine`."""

Searches = Sequence[tuple[str, float | None]]
"""Search configurations tried in turn, each with its seconds cap (None: no cap)."""

_CREDITS = Credits(
    name="Fast Downward (cpartnr's engine)",
    author="Uni Basel team and contributors; engine wrapper by cpartnr",
    contact="https://www.fast-downward.org",
    website="https://www.fast-downward.org",
    license="GPLv3",
    short_description="Fast Downward: in-process translation, one search binary run.",
    long_description="Fast Downward's translator and search, as packaged by up_fast_downward.",
)


def register(environment: Environment | None = None) -> None:
    """Add both engines to the factory of ``environment`` (default: the global one)."""
    from unified_planning.environment import get_environment

    factory = (environment or get_environment()).factory
    for name, cls in ((ENGINE, FastDownwardEngine), (OPTIMAL_ENGINE, OptimalFastDownwardEngine)):
        if name not in factory.engines:
            factory.add_engine(name, __name__, cls.__name__)


class FastDownwardEngine(Engine, OneshotPlannerMixin):  # type: ignore[misc]
    """Fast Downward through cpartnr's in-process translator: satisficing searches."""

    optimal = False
    """Whether the searches are optimal and complete (see :class:`OptimalFastDownwardEngine`)."""

    def __init__(
        self, searches: Searches = ((SEARCHES["lama-first"], None),), **options: object
    ) -> None:
        Engine.__init__(self)
        OneshotPlannerMixin.__init__(self)
        if not searches:
            raise ValueError("the engine needs at least one search configuration")
        if options:
            raise ValueError(f"unknown engine parameters: {', '.join(sorted(options))}")
        self.searches = tuple((str(c), cap) for c, cap in searches)

    @property
    def name(self) -> str:
        """The factory name."""
        return OPTIMAL_ENGINE if self.optimal else ENGINE

    @staticmethod
    def get_credits(**kwargs: object) -> Credits:
        """Fast Downward's credits (unified-planning prints them unless told not to)."""
        return _CREDITS

    @staticmethod
    def supported_kind() -> ProblemKind:
        """Classical planning with costs: what the translator and the searches take."""
        kind = ProblemKind(version=2)
        kind.set_problem_class("ACTION_BASED")
        for typing in ("FLAT_TYPING", "HIERARCHICAL_TYPING"):
            kind.set_typing(typing)
        for condition in (
            "NEGATIVE_CONDITIONS",
            "DISJUNCTIVE_CONDITIONS",
            "EXISTENTIAL_CONDITIONS",
            "UNIVERSAL_CONDITIONS",
            "EQUALITIES",
        ):
            kind.set_conditions_kind(condition)
        for effect in ("CONDITIONAL_EFFECTS", "FORALL_EFFECTS"):
            kind.set_effects_kind(effect)
        # Bounded integer fluents appear only as the static costs of actions.
        kind.set_numbers("BOUNDED_TYPES")
        kind.set_quality_metrics("ACTIONS_COST")
        kind.set_quality_metrics("PLAN_LENGTH")
        kind.set_actions_cost_kind("STATIC_FLUENTS_IN_ACTIONS_COST")
        kind.set_actions_cost_kind("INT_NUMBERS_IN_ACTIONS_COST")
        return kind

    @staticmethod
    def supports(problem_kind: ProblemKind) -> bool:
        """Whether a problem of this kind can be solved."""
        return bool(problem_kind <= FastDownwardEngine.supported_kind())

    @staticmethod
    def satisfies(optimality_guarantee: OptimalityGuarantee) -> bool:
        """Satisficing only."""
        return bool(optimality_guarantee == OptimalityGuarantee.SATISFICING)

    def solve(
        self,
        problem: Problem,
        heuristic: Callable[[State], float | None] | None = None,
        timeout: float | None = None,
        output_stream: IO[str] | None = None,
        warm_start_plan: SequentialPlan | None = None,
        **kwargs: object,
    ) -> PlanGenerationResult:
        """Solve ``problem`` within ``timeout`` seconds (None: no limit).

        As unified-planning's ``OneshotPlannerMixin.solve``, but with ``skip_checks`` set
        the problem's kind is not computed at all (it walks the whole problem: tens of
        milliseconds on an oracle stage, for a check its compiler already guarantees).
        """
        if self.skip_checks:
            return self._solve(problem, heuristic, timeout, output_stream)
        result: PlanGenerationResult = super().solve(
            problem, heuristic, timeout, output_stream, warm_start_plan, **kwargs
        )
        return result

    def _solve(
        self,
        problem: Problem,
        heuristic: Callable[[State], float | None] | None = None,
        timeout: float | None = None,
        output_stream: IO[str] | None = None,
    ) -> PlanGenerationResult:
        from unified_planning.io import PDDLWriter

        if heuristic is not None:
            warnings.warn(f"{self.name} does not take a custom heuristic", stacklevel=2)
        deadline = None if timeout is None else time.perf_counter() + timeout
        writer = PDDLWriter(problem)
        try:
            sas = translate(writer.get_domain(), writer.get_problem())
        except SystemExit as exc:  # the translator gives up by exiting; that is not ours to do
            return self._result(Status.INTERNAL_ERROR, None, f"the translator exited: {exc.code}")
        status, log = Status.INTERNAL_ERROR, ""
        with tempfile.TemporaryDirectory(prefix="cpartnr-fd-") as tmp:
            for config, cap in self.searches:
                left = None if deadline is None else deadline - time.perf_counter()
                limit = left if cap is None else cap if left is None else min(left, cap)
                status, plan_text, log = _search(Path(tmp), sas, config, limit, self.optimal)
                if output_stream is not None:
                    output_stream.write(log)
                if plan_text is not None:
                    return self._result(status, _read_plan(plan_text, writer))
                if status in (Status.UNSOLVABLE_PROVEN, Status.UNSOLVABLE_INCOMPLETELY):
                    break
        failed = status in (Status.INTERNAL_ERROR, Status.MEMOUT, Status.UNSUPPORTED_PROBLEM)
        return self._result(status, None, _last_words(log) if failed else "")

    def _result(
        self, status: Status, plan: SequentialPlan | None, error: str = ""
    ) -> PlanGenerationResult:
        logs = [LogMessage(LogLevel.ERROR, error)] if error else []
        return PlanGenerationResult(status, plan, self.name, log_messages=logs)


class OptimalFastDownwardEngine(FastDownwardEngine):
    """Fast Downward with optimal, complete searches (default: A* with LM-cut)."""

    optimal = True

    def __init__(
        self, searches: Searches = ((SEARCHES["lmcut"], None),), **options: object
    ) -> None:
        super().__init__(searches, **options)

    @staticmethod
    def satisfies(optimality_guarantee: OptimalityGuarantee) -> bool:
        """Optimal, so satisficing too."""
        return True


def translate(domain: str, problem: str) -> str:
    """Fast Downward's translator on PDDL text, in this process: the SAS+ task's text.

    The translator reads its settings from a module of its own; they are set once per
    process, to the defaults (:func:`_translator_defaults`), and never changed: each
    call's input is passed as arguments.
    """
    from fast_downward.translate import (  # type: ignore[import-untyped]
        main,
        normalize,
        pddl_parser,
    )

    _translator_defaults()
    lisp = pddl_parser.lisp_parser.parse_nested_list
    out = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()):  # its timers print
        task = pddl_parser.parsing_functions.parse_task(
            lisp(io.StringIO(domain)), lisp(io.StringIO(problem))
        )
        normalize.normalize(task)
        main.pddl_to_sas(task).output(out)
    return out.getvalue()


@cache
def _translator_defaults() -> None:
    """Give the translator its default settings, unless someone in this process did."""
    from fast_downward.translate import options

    if options.options is None:
        options.set_options(["domain.pddl", "problem.pddl"])  # the names are never read


@cache
def search_binary() -> Path:
    """Fast Downward's search binary, where its driver (in ``up_fast_downward``) finds it."""
    from up_fast_downward.downward.driver import run_components

    return Path(run_components.try_get_executable("release", run_components.REL_SEARCH_PATH))


def _search(
    folder: Path, sas: str, config: str, timeout: float | None, optimal: bool
) -> tuple[Status, str | None, str]:
    """One run of the search binary on a SAS+ task: (status, plan text or None, its output).

    ``optimal``: the configuration is an optimal (and complete) search.
    """
    if timeout is not None and timeout <= 0:
        return Status.TIMEOUT, None, ""
    plan_file = folder / "plan"
    plan_file.unlink(missing_ok=True)
    cmd = [str(search_binary()), "--search", config, "--internal-plan-file", plan_file.name]
    try:
        proc = subprocess.run(
            cmd, cwd=folder, input=sas, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return Status.TIMEOUT, None, ""
    log = proc.stdout + proc.stderr
    if proc.returncode in (0, 1, 2, 3) and plan_file.exists():
        solved = Status.SOLVED_OPTIMALLY if optimal else Status.SOLVED_SATISFICING
        return solved, plan_file.read_text(encoding="utf-8"), log
    return exit_status(proc.returncode, optimal), None, log


def _last_words(log: str) -> str:
    """What a failed search said last: its output's last three non-empty lines, joined."""
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    return " / ".join(lines[-3:])[:300]


def exit_status(code: int, optimal: bool) -> Status:
    """Fast Downward's exit code of a run that left no plan, as a planner status.

    As ``up_fast_downward``'s ``_result_status``: 10 (translator) and 11 (search) prove
    the task unsolvable; 12 and 13 end an incomplete search; a run that "succeeds" without
    a plan proves nothing unless the search is complete (``optimal``); 21 and 23 are out
    of time, 20, 22, 24 out of memory, 34 an unsupported problem, anything else an error.
    """
    if code in (0, 1, 2, 3):
        return Status.UNSOLVABLE_PROVEN if optimal else Status.UNSOLVABLE_INCOMPLETELY
    if code in (10, 11):
        return Status.UNSOLVABLE_PROVEN
    if code in (12, 13):
        return Status.UNSOLVABLE_INCOMPLETELY
    if code == 34:
        return Status.UNSUPPORTED_PROBLEM
    if code in (21, 23):
        return Status.TIMEOUT
    if code in (20, 22, 24):
        return Status.MEMOUT
    return Status.INTERNAL_ERROR


def _read_plan(text: str, writer: PDDLWriter) -> SequentialPlan:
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
