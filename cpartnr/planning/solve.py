"""Solve one episode: compile, plan stage by stage, check the plan with the evaluator.

:func:`solve_episode` is the oracle's entry point. The episode is planned in the stages of
its temporal DAG (:mod:`cpartnr.planning.goals`); each stage starts from the world the
previous one left. The whole sequential plan is then replayed on a :class:`WorldState`
and scored by the real evaluator (:func:`cpartnr.tasks.evaluation.evaluate_states`): a
plan that does not score ``success`` is reported as an error of the oracle, never
handed on. Only final results (solved, or proven unsolvable) are cached on disk, by the
checksum of scene, episode, domain, planner settings and the planning code; an unsolved
(incomplete search), timed-out or failed solve is tried again on the next run.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, NotRequired

from typing_extensions import TypedDict

from cpartnr.planning.cache import ResultCache, result_key
from cpartnr.planning.compile import (
    AGENTS,
    CompiledTask,
    build_problem,
    compile_task,
    start_name,
    state_facts,
)
from cpartnr.planning.domain import DomainModel, load_domain
from cpartnr.planning.formula import Atom, Formula
from cpartnr.planning.goals import GoalError
from cpartnr.planning.planners import PlannerSettings, PlanStatus, run_planner
from cpartnr.planning.steps import PlanStep
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.tasks.constraints import arg_constrained
from cpartnr.tasks.evaluation import EvalResult, evaluate_states
from cpartnr.tasks.models import Episode, TemporalConstraint
from cpartnr.tasks.propositions import holds, satisfying_values
from cpartnr.tasks.state import WorldState

if TYPE_CHECKING:
    from pydantic import TypeAdapter

Snapshot = tuple[int, WorldState, str | None]


class OracleResultJSON(TypedDict):
    """:class:`OracleResult` as JSON (the cache's format)."""

    episode_id: str
    status: str
    plan: list[list[str]]
    cost_steps: int | None
    solve_s: float
    stages: int
    stage_sizes: list[int]
    planner: str
    reason: str
    optimal: NotRequired[bool]


@dataclass(frozen=True)
class OracleResult:
    """The oracle's answer for one episode.

    Attributes:
        episode_id: the episode.
        status: solved, unsolvable (proven), unsolved (incomplete search), timeout or
            error; ``plan`` is non-empty only if solved (an episode whose goal already
            holds is solved by the empty plan).
        plan: the sequential plan, every stage in order.
        cost_steps: the plan's total duration in sim steps (both agents' actions summed).
        solve_s: wall time of compiling, planning and checking (of the original solve
            when the result comes from the cache).
        stages: how many stages the episode was planned in.
        stage_sizes: how many plan steps each stage took, in order.
        planner: planner and search, e.g. ``fast-downward/lama-first``.
        reason: why it is not solved ("" when solved).
        cached: whether the result was read from the cache.
        optimal: solved, and every stage's plan is cost-optimal (from a search that
            guarantees it, e.g. ``lmcut``; stages with nothing to do count as optimal).
    """

    episode_id: str
    status: PlanStatus
    plan: tuple[PlanStep, ...] = ()
    cost_steps: int | None = None
    solve_s: float = 0.0
    stages: int = 0
    stage_sizes: tuple[int, ...] = ()
    planner: str = ""
    reason: str = ""
    cached: bool = False
    optimal: bool = False

    def __post_init__(self) -> None:
        if self.status != PlanStatus.SOLVED and (self.plan or self.optimal):
            raise ValueError(f"a {self.status.value} result carries no plan")

    @property
    def plan_length(self) -> int:
        """The number of steps of the plan."""
        return len(self.plan)

    def to_json(self) -> OracleResultJSON:
        """A JSON-ready dict (the cache's format)."""
        return {
            "episode_id": self.episode_id,
            "status": self.status.value,
            "plan": [s.to_json() for s in self.plan],
            "cost_steps": self.cost_steps,
            "solve_s": self.solve_s,
            "stages": self.stages,
            "stage_sizes": list(self.stage_sizes),
            "planner": self.planner,
            "reason": self.reason,
            "optimal": self.optimal,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, object], cached: bool = False) -> OracleResult:
        """The inverse of :meth:`to_json` (validated: a malformed entry raises ``ValueError``)."""
        d = _json_adapter().validate_python(data)
        return cls(
            episode_id=d["episode_id"],
            status=PlanStatus(d["status"]),
            plan=tuple(PlanStep.from_json(s) for s in d["plan"]),
            cost_steps=d["cost_steps"],
            solve_s=d["solve_s"],
            stages=d["stages"],
            stage_sizes=tuple(d["stage_sizes"]),
            planner=d["planner"],
            reason=d["reason"],
            cached=cached,
            optimal=d.get("optimal", False),
        )


@cache
def _json_adapter() -> TypeAdapter[OracleResultJSON]:
    from pydantic import TypeAdapter

    return TypeAdapter(OracleResultJSON)


def solve_episode(
    scene: Scene,
    episode: Episode,
    *,
    planner: str = "fast-downward",
    search: str = "lama-first",
    time_limit: float = 60.0,
    cache_dir: Path | str | None = None,
    domain: DomainModel | None = None,
    geometry: Geometry | None = None,
) -> OracleResult:
    """Solve one episode with full observability (the oracle's bound).

    Args:
        scene: the house.
        episode: the task (its scene must be ``scene``).
        planner: ``fast-downward`` or ``pyperplan``.
        search: ``lama-first`` (satisficing, blind to costs), ``wastar`` (weighted A* on
            the costs) or ``lmcut`` (optimal per stage); Fast Downward only.
        time_limit: seconds for all stages together.
        cache_dir: a folder for cached results (None: no cache).
        domain: the domain model (default: ``domains/cpartnr.pddl``, read once per process).
        geometry: the scene's geometry, if one is at hand.

    Raises:
        UnknownNameError: for an unknown planner or search.
    """
    settings = PlannerSettings(planner, search, time_limit)  # type: ignore[arg-type]
    model = domain or load_domain()
    cache = ResultCache(Path(cache_dir)) if cache_dir is not None else None
    key = result_key(scene, episode, model.text, settings.key()) if cache else ""
    if cache is not None:
        found = _from_cache(cache.get(key))
        if found is not None:
            return found
    result = _solve(scene, episode, settings, model, geometry)
    if cache is not None and result.status.proven:
        cache.put(key, result.to_json())
    return result


def cached_result(
    scene: Scene,
    episode: Episode,
    cache_dir: Path | str,
    *,
    planner: str = "fast-downward",
    search: str = "lmcut",
    domain: DomainModel | None = None,
) -> OracleResult | None:
    """A final result of an optimal search from the cache, or None (nothing is solved).

    What ``cpartnr oracle --search lmcut`` stored, whatever its time limit: the oracle's
    other runs (``ablate``'s) take it as a candidate best plan without searching again.
    """
    settings = PlannerSettings(planner, search)  # type: ignore[arg-type]
    model = domain or load_domain()
    key = result_key(scene, episode, model.text, settings.key())
    return _from_cache(ResultCache(Path(cache_dir)).get(key))


def _from_cache(found: Mapping[str, object] | None) -> OracleResult | None:
    """A cache entry as a result; an entry of another shape is a miss, as an unreadable one."""
    if found is None:
        return None
    try:
        return OracleResult.from_json(found, cached=True)
    except ValueError:
        return None


def _solve(
    scene: Scene,
    episode: Episode,
    settings: PlannerSettings,
    model: DomainModel,
    geometry: Geometry | None,
) -> OracleResult:
    start = time.perf_counter()
    name = f"{settings.planner}/{settings.search}"

    def done(status: PlanStatus, reason: str = "", run: _StagedRun | None = None) -> OracleResult:
        plan = tuple(run.plan) if run and status == PlanStatus.SOLVED else ()
        cost = run.cost if run and status == PlanStatus.SOLVED else None
        stages = run.task.spec.stage_count if run else 0
        sizes = tuple(run.sizes) if run and status == PlanStatus.SOLVED else ()
        optimal = bool(run and status == PlanStatus.SOLVED and run.optimal)
        elapsed = time.perf_counter() - start
        return OracleResult(
            episode.episode_id, status, plan, cost, elapsed, stages, sizes, name, reason,
            optimal=optimal,
        )  # fmt: skip

    try:
        task = compile_task(scene, episode, geometry)
    except GoalError as exc:
        return done(PlanStatus.ERROR, f"cannot compile the goals: {exc}")
    blocked = _temporal_children_holding(scene, episode)
    if blocked:
        reason = f"propositions {blocked} hold at the start, so they cannot follow their parents"
        return done(PlanStatus.UNSOLVABLE, reason)
    run = _StagedRun(task, WorldState.initial(scene, episode))
    for stage in range(task.spec.stage_count):
        goals = task.spec.stage_goal(stage, run.recorded())
        if not goals:
            run.sizes.append(0)
            continue
        facts = state_facts(task, run.world, run.positions)
        costs = settings.planner != "pyperplan"
        try:
            problem = build_problem(model, task, facts, goals, f"stage-{stage}", True, costs)
        except Exception as exc:  # unified-planning refused a name or an expression
            return done(PlanStatus.ERROR, f"stage {stage}: cannot build the problem: {exc}", run)
        remaining = settings.time_limit - (time.perf_counter() - start)
        outcome = run_planner(problem, settings, remaining)
        if outcome.status != PlanStatus.SOLVED:
            return done(outcome.status, f"stage {stage}: {outcome.reason}", run)
        run.extend(outcome.steps)
        run.optimal = run.optimal and outcome.optimal
    score = run.score()
    if not score.success:
        missing = [i for i, ok in enumerate(score.counted) if not ok]
        reason = f"the plan does not satisfy propositions {missing} (checked by the evaluator)"
        return done(PlanStatus.ERROR, reason, run)
    return done(PlanStatus.SOLVED, "", run)


@dataclass(frozen=True)
class StageProblem:
    """One stage of a solved plan: where it started, what it had to reach, what it did."""

    stage: int
    facts: tuple[Atom, ...]
    goals: tuple[Formula, ...]
    steps: tuple[PlanStep, ...]


def stage_problems(scene: Scene, episode: Episode, result: OracleResult) -> list[StageProblem]:
    """Rebuild the stage problems a solved result went through (for checks and export).

    Each stage starts from the world the previous stage's steps left, exactly as when
    it was solved.
    """
    task = compile_task(scene, episode)
    run = _StagedRun(task, WorldState.initial(scene, episode))
    out: list[StageProblem] = []
    start = 0
    for stage, size in enumerate(result.stage_sizes):
        steps = result.plan[start : start + size]
        start += size
        goals = task.spec.stage_goal(stage, run.recorded())
        facts = state_facts(task, run.world, run.positions)
        out.append(StageProblem(stage, tuple(facts), tuple(goals), tuple(steps)))
        run.extend(steps)
    return out


def _temporal_children_holding(scene: Scene, episode: Episode) -> list[int]:
    """Propositions with a temporal parent that already hold at step 0 (never counted)."""
    children = {
        b
        for con in episode.evaluation.constraints
        if isinstance(con, TemporalConstraint)
        for _, b in con.args.dag_edges
    }
    state = WorldState.initial(scene, episode)
    props = episode.evaluation.propositions
    return sorted(i for i in children if holds(props[i], state))


@dataclass
class _StagedRun:
    """The plan so far, and the world, agent positions and snapshots it leads to."""

    task: CompiledTask
    world: WorldState
    plan: list[PlanStep] = field(default_factory=list)
    positions: dict[str, str] = field(default_factory=dict)
    snapshots: list[Snapshot] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    cost: int = 0
    optimal: bool = True

    def __post_init__(self) -> None:
        self.positions = {a: start_name(a) for a in AGENTS}
        self.snapshots = [(0, self.world.copy(), None)]

    def extend(self, steps: Sequence[PlanStep]) -> None:
        """Apply a stage's steps; each takes effect at its start, as in the simulator."""
        for step in steps:
            if step.name == "navigate":
                self.positions[step.agent] = step.args[2]
            if step.apply(self.world):
                self.snapshots.append((self.cost, self.world.copy(), step.agent))
            self.cost += step.duration(self.task.nav)
            self.plan.append(step)
        self.sizes.append(len(steps))

    def recorded(self) -> dict[int, dict[str, frozenset[str]]]:
        """Values each Same/DifferentArg-constrained proposition was satisfied with so far."""
        props = self.task.episode.evaluation.propositions
        out: dict[int, dict[str, frozenset[str]]] = {}
        for i, args in arg_constrained(self.task.episode.evaluation).items():
            out[i] = {
                arg: frozenset().union(
                    *(satisfying_values(props[i], s, arg) for _, s, _ in self.snapshots)
                )
                for arg in args
            }
        return out

    def score(self) -> EvalResult:
        """The evaluator's verdict on the sequential plan."""
        return evaluate_states(self.task.episode, self.snapshots)
