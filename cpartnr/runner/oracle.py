"""The oracle pipeline: solve each episode, schedule the plan, replay it, one row each.

:func:`run_oracle` is what ``cpartnr oracle`` (and ``ablate``'s oracle row) runs. Each
episode is solved by :func:`cpartnr.planning.solve_episode` (cached in the user cache
folder, :func:`cpartnr.planning.cache.default_cache_dir`), scheduled for the two agents
(:func:`cpartnr.planning.build_schedule`) and played in the simulator by two
:class:`~cpartnr.agents.oracle.OracleAgent` with full observability
(:func:`replay_schedule`). Episodes run on the runner's executors (inline, forked worker
processes, or Ray actors); rows come back in the given order. With a run directory, the oracle's
lines follow a sweep's resume rules (:mod:`cpartnr.runner.oracle_rundir`).

``makespan_steps`` is the schedule's length, its waits included (an agent that waits
turns on the spot, 10 steps a time): the replay's ``sim_steps`` equals it by construction
(:data:`~cpartnr.planning.schedule.REPLAY_CONSTANT`, 0). A schedule whose replay the
simulator scores or times otherwise is replaced by the sequential one (``schedule``:
``parallel`` or ``sequential``), which is played as planned too.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.runner.episode import Finished, Task
from cpartnr.runner.executor import Executor, InlineExecutor, ProcessExecutor
from cpartnr.runner.oracle_pairs import Pair as Pair
from cpartnr.runner.oracle_pairs import load_pairs as load_pairs
from cpartnr.runner.oracle_rundir import ORACLE, open_oracle_rundir, oracle_config, record_of

if TYPE_CHECKING:
    from cpartnr.planning.compile import CompiledTask
    from cpartnr.planning.schedule import Schedule, ScheduledAction
    from cpartnr.planning.solve import OracleResult
    from cpartnr.scene.geometry import Geometry
    from cpartnr.scene.models import Scene
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode

Row = dict[str, object]
"""One episode's JSON line (``--json``, ``results.jsonl``'s oracle fields)."""


@dataclass(frozen=True)
class OracleOptions:
    """What every episode of one oracle run is solved and replayed with.

    ``cache`` is the result cache folder (None: no cache, nothing stored).
    """

    planner: str = "fast-downward"
    search: str = "lama-first"
    time_limit: float = 60.0
    cache: Path | None = None
    replay: bool = True

    def __post_init__(self) -> None:
        from cpartnr.planning.planners import PlannerSettings

        PlannerSettings(self.planner, self.search, self.time_limit)  # type: ignore[arg-type]


# --- the replay -----------------------------------------------------------------------


def replay_config(**overrides: object) -> SimConfig:
    """The simulator options of an oracle replay.

    Full observability; no message channel; the planning-cycle cap lifted to the step
    limit (Waits are decisions too, and the cap is an LLM safeguard, not a task rule).
    """
    from cpartnr.sim.config import NO_MESSAGE, STEP_LIMIT, SimConfig

    options: dict[str, object] = {
        "condition": NO_MESSAGE,
        "full_observability": True,
        "max_planning_cycles": STEP_LIMIT,
    }
    options.update(overrides)
    return SimConfig.model_validate(options)


async def replay_schedule(
    scene: Scene,
    episode: Episode,
    schedule: Schedule,
    *,
    geometry: Geometry | None = None,
    record_events: bool = False,
) -> tuple[EpisodeOutcome, list[tuple[str, str, str]]]:
    """Play a schedule in the simulator with two OracleAgents.

    Returns:
        The outcome, and every failed call as ``(agent, call, result text)``.
    """
    from cpartnr.agents.oracle import OracleAgent
    from cpartnr.protocol.agent import AGENT_IDS
    from cpartnr.sim.engine import run_episode

    agents = {a: OracleAgent(a, schedule) for a in AGENT_IDS}
    outcome = await run_episode(
        scene, episode, agents, replay_config(), geometry=geometry, record_events=record_events
    )
    failures = [(a, text, result) for a, agent in agents.items() for text, result in agent.failures]
    return outcome, failures


# --- one episode, end to end ----------------------------------------------------------


async def oracle_row(scene: Scene, episode: Episode, opts: OracleOptions) -> Row:
    """Solve, schedule and replay one episode; the JSON object ``--json`` prints.

    The best plan is the solved candidate whose schedule is shortest: the search's own,
    and an optimal search's result from the cache when there is one (``cpartnr oracle
    --search lmcut`` stores them; none is searched for here).
    """
    from cpartnr.planning import solve_episode
    from cpartnr.planning.bound import lower_bound
    from cpartnr.planning.planners import objective, plan_status

    wall = time.perf_counter()
    bound = lower_bound(scene, episode)
    result = solve_episode(
        scene,
        episode,
        planner=opts.planner,
        search=opts.search,
        time_limit=opts.time_limit,
        cache_dir=opts.cache,
    )
    chosen, schedule, proven, task = _best_plan(scene, episode, result, opts)
    search = chosen.planner.partition("/")[2] or opts.search
    row: Row = {
        "episode_id": episode.episode_id,
        "scene_id": scene.scene_id,
        "categories": list(episode.categories),
        "status": chosen.status.value,
        "optimal": chosen.optimal,
        "plan_status": plan_status(chosen.status.value, chosen.optimal, chosen.stages),
        "objective": objective(opts.planner, search),
        "planner": chosen.planner,
        "reason": chosen.reason,
        "plan": [],
        "plan_length": chosen.plan_length,
        "cost_steps": chosen.cost_steps,
        "optimal_cost_steps": proven,
        "schedule": None,
        "makespan_steps": None,
        "robot_share": None,
        "solve_s": round(result.solve_s, 4),
        "cached": result.cached,
        "sim_success": None,
        "sim_steps": None,
        "best_plan_steps": None,
        "lower_bound_steps": bound.steps,
        "lower_bound": bound.to_json(),
        "sim": None,
    }
    if schedule is not None and task is not None:
        await _play_best(scene, episode, task, chosen, schedule, row, opts.replay)
    row["wall_s"] = round(time.perf_counter() - wall, 4)
    return row


def _best_plan(
    scene: Scene, episode: Episode, result: OracleResult, opts: OracleOptions
) -> tuple[OracleResult, Schedule | None, int | None, CompiledTask | None]:
    """(the chosen result, its schedule, the proven optimal total cost, the compiled task).

    Schedule and task are None when no candidate is solved.
    """
    from cpartnr.planning import PlanStatus, build_schedule, compile_task
    from cpartnr.planning.solve import cached_result

    candidates = [result] if result.status == PlanStatus.SOLVED else []
    proven = None
    if opts.cache is not None and opts.planner == "fast-downward" and opts.search != "lmcut":
        optimal = cached_result(scene, episode, opts.cache)
        if optimal is not None and optimal.status == PlanStatus.SOLVED:
            candidates.append(optimal)
    if result.status == PlanStatus.SOLVED and result.optimal:
        proven = result.cost_steps
    for c in candidates:
        if c.optimal and c.stages <= 1:
            proven = c.cost_steps
    if not candidates:
        return result, None, proven, None
    task = compile_task(scene, episode)
    schedules = [(build_schedule(task, c.plan), c) for c in candidates]
    schedule, chosen = min(schedules, key=lambda sc: (sc[0].makespan, not sc[1].optimal))
    return chosen, schedule, proven, task


async def _play_best(
    scene: Scene, episode: Episode, task: CompiledTask, chosen: OracleResult,
    schedule: Schedule, row: Row,
    replay: bool,
) -> None:  # fmt: skip
    """Replay the best plan's schedule (in order if the simulator plays it otherwise)."""
    from cpartnr.planning.schedule import sequential_schedule

    replayed = await _replay(scene, episode, schedule) if replay else None
    if replayed is not None and not _as_planned(replayed, schedule) and schedule.parallel:
        # The simulator scores or times the two agents' overlap otherwise than the
        # schedule's own evaluation: replay one action after the other.
        schedule = sequential_schedule(task, chosen.plan)
        replayed = await _replay(scene, episode, schedule)
    row["plan"] = [_scheduled(a) for a in schedule.actions]
    row["schedule"] = "parallel" if schedule.parallel else "sequential"
    row["makespan_steps"] = schedule.makespan
    row["robot_share"] = schedule.robot_share
    if replayed is not None:
        row.update(replayed)
        if _as_planned(replayed, schedule):
            row["best_plan_steps"] = schedule.makespan


def _as_planned(replayed: Row, schedule: Schedule) -> bool:
    """Whether a replay succeeded and ended at the schedule's makespan (+ the constant)."""
    from cpartnr.planning.schedule import REPLAY_CONSTANT

    steps = replayed["sim_steps"]
    return bool(replayed["sim_success"]) and steps == schedule.makespan + REPLAY_CONSTANT


def _scheduled(action: ScheduledAction) -> Row:
    return {
        "agent": action.agent,
        "action": str(action.step),
        "waits": len(action.waits),
        "calls": [text for text, _ in action.calls],
        "start": action.start,
        "end": action.end,
    }


async def _replay(scene: Scene, episode: Episode, schedule: Schedule) -> Row:
    outcome, failures = await replay_schedule(scene, episode, schedule)
    m = outcome.metrics
    return {
        "sim_success": m.success,
        "sim_steps": m.sim_steps,
        "robot_share": m.robot_share,
        "sim": {
            "percent_complete": m.percent_complete,
            "truncated": m.truncated,
            "planning_cycles": dict(m.planning_cycles),
            "error": outcome.error,
            "failures": [list(f) for f in failures],
        },
    }


def row_ok(row: Row) -> bool:
    """Whether an episode was solved and (if replayed) its replay succeeded as planned."""
    if row["status"] != "solved" or row["sim_success"] is False:
        return False
    return row["sim_success"] is None or row["best_plan_steps"] is not None


class OracleRunner:
    """Plays oracle tasks in one process (an executor's runner): a task's line is its row."""

    def __init__(self, pairs: Iterable[Pair], opts: OracleOptions) -> None:
        self.pairs = {e.episode_id: (s, e) for s, e in pairs}
        self.opts = opts

    async def run(self, task: Task) -> Finished:
        """Solve, schedule and replay one episode."""
        import json

        scene, episode = self.pairs[task.episode_id]
        row = await oracle_row(scene, episode, self.opts)
        key = (task.episode_id, ORACLE, ORACLE)
        return Finished(key, json.dumps(row), bool(row["sim_success"]), row_ok(row))


# --- many episodes --------------------------------------------------------------------


@dataclass(frozen=True)
class OracleRequest:
    """One oracle run: the episodes, their data's checksum, the options, where to write.

    Attributes:
        pairs: the (scene, episode) pairs, in order.
        checksum: the checksum of the data they come from (run.json's).
        options: the solve and replay options.
        workers: worker processes (1: this process).
        out: a run directory to add the oracle's lines to (None: none).
        command: the command line, for run.json.
        executor: ``auto`` (inline or forked workers) or ``ray`` (``workers`` Ray actors).
        ray_address: the Ray cluster (None: a local instance).
    """

    pairs: Sequence[Pair]
    checksum: str
    options: OracleOptions = field(default_factory=OracleOptions)
    workers: int = 1
    out: Path | None = None
    command: Sequence[str] = ()
    executor: str = "auto"
    ray_address: str | None = None


def run_oracle(
    request: OracleRequest,
    *,
    on_row: Callable[[Row], None] | None = None,
    on_skip: Callable[[int], None] | None = None,
) -> list[Row]:
    """Every row of the request's episodes not yet in its run directory, in their order.

    ``on_skip`` hears how many episodes the run directory already has (before any solve);
    ``on_row`` hears each row as soon as it and every row before it are ready (and
    written to the run directory).

    Raises:
        CpartnrError: a bad request (``workers`` < 1) or run directory.
        ConfigMismatchError: the run directory's oracle lines have another configuration.
    """
    from cpartnr.errors import CpartnrError

    if request.workers < 1:
        raise CpartnrError("--workers must be at least 1")
    pairs = list(request.pairs)
    lock = None
    if request.out is not None:
        from cpartnr.runner.lock import RunLock

        # One writer per run directory, as for a sweep: taken before anything is read.
        lock = RunLock(request.out)
        lock.acquire()
    try:
        return _run_locked(request, pairs, on_row, on_skip)
    finally:
        if lock is not None:
            lock.release()


def _run_locked(
    request: OracleRequest,
    pairs: list[Pair],
    on_row: Callable[[Row], None] | None,
    on_skip: Callable[[int], None] | None,
) -> list[Row]:
    rundir = None
    if request.out is not None:
        opts = request.options
        config = oracle_config(opts.planner, opts.search, opts.time_limit)
        rundir, done = open_oracle_rundir(
            request.out, config, request.checksum, list(request.command)
        )
        if done and on_skip is not None:
            on_skip(len(done))
        pairs = [(s, e) for s, e in pairs if e.episode_id not in done]
    rows: list[Row] = []

    def emit(row: Row) -> None:
        rows.append(row)
        if rundir is not None:
            rundir.append(record_of(row, rundir.run_id).model_dump_json())
        if on_row is not None:
            on_row(row)

    try:
        _play(pairs, request, emit)
    finally:
        if rundir is not None:
            rundir.close()
    return rows


def _play(pairs: list[Pair], request: OracleRequest, emit: Callable[[Row], None]) -> None:
    """Emit every pair's row in the given order (workers finish them in any order)."""
    import json

    if not pairs:
        return
    tasks = [Task(e.episode_id, ORACLE) for _, e in pairs]
    order = {e.episode_id: i for i, (_, e) in enumerate(pairs)}
    ready: dict[int, Row] = {}
    executor = _executor(pairs, request)

    async def drive() -> None:
        following = 0
        async for finished in executor.results(tasks):
            ready[order[finished.key[0]]] = json.loads(finished.line)
            while following in ready:
                emit(ready.pop(following))
                following += 1

    executor.start()
    try:
        asyncio.run(drive())
    finally:
        executor.close()


@dataclass(frozen=True)
class OracleRunnerFactory:
    """A picklable recipe of an oracle runner, for Ray actors: the pairs and the options.

    The pairs travel with it (the oracle also plays scene and episode files, which need
    not be readable where the actors run).
    """

    pairs: tuple[Pair, ...]
    opts: OracleOptions

    def __call__(self) -> OracleRunner:
        """The runner."""
        return OracleRunner(self.pairs, self.opts)


def _executor(pairs: list[Pair], request: OracleRequest) -> Executor:
    """Inline for one worker (or one episode), forked workers sharing the domain, or Ray."""
    opts, workers = request.options, request.workers
    if request.executor == "ray":
        from cpartnr.runner.ray_executor import RayExecutor

        factory = OracleRunnerFactory(tuple(pairs), opts)
        return RayExecutor(factory, address=request.ray_address, num_cpus=workers)

    def make() -> OracleRunner:
        return OracleRunner(pairs, opts)

    if workers == 1 or len(pairs) <= 1 or not ProcessExecutor.available():
        return InlineExecutor(make)
    from cpartnr.planning import load_domain

    load_domain()  # read once here; forked workers inherit it
    return ProcessExecutor(make, workers)


def solvability_check() -> Callable[[Scene, Episode], str | None]:
    """A check that solves an episode with the oracle: None if solved, else its status name.

    The check of ``cpartnr tasks verify --solvable`` and ``tasks generate --solvable``:
    the default planner, search and time limit, no cache.
    """
    from cpartnr.planning import PlanStatus, solve_episode

    def check(scene: Scene, episode: Episode) -> str | None:
        status = solve_episode(scene, episode).status
        return None if status == PlanStatus.SOLVED else str(status.name)

    return check
