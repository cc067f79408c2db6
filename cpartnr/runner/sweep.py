"""A sweep: episodes x conditions x one pair of agent kinds, into a run directory.

:func:`sweep` is the whole thing: load and select the episodes, open (or resume) the run
directory, plan the tasks still missing, pick an executor, and drive it, appending each
result line as it arrives. The driver is async: LLM agents keep many episodes in flight in
one process; scripted agents are CPU-bound and spread over worker processes.
"""

from __future__ import annotations

import asyncio
import dataclasses
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from cpartnr.errors import CpartnrError, UnknownNameError
from cpartnr.jsontypes import JSONObject, as_object
from cpartnr.runner.config import SweepConfig
from cpartnr.runner.episode import (
    AgentResources,
    AgentSpec,
    EpisodeRunner,
    Task,
    agents_label,
    registry_factory,
)
from cpartnr.runner.executor import (
    AsyncExecutor,
    Executor,
    GuardedRunner,
    InlineExecutor,
    ProcessExecutor,
)
from cpartnr.runner.heap import frozen_heap
from cpartnr.runner.interrupts import Interrupts, SweepInterrupted, no_half_run
from cpartnr.runner.lock import RunLock
from cpartnr.runner.progress import NullProgress as NullProgress
from cpartnr.runner.progress import Progress as Progress
from cpartnr.runner.rundir import RunDir, jsonable, save_dataset
from cpartnr.runner.shard import ShardSpec, parse_shard, select_shard
from cpartnr.sim.config import Condition, SimConfig
from cpartnr.tasks.models import CATEGORIES, Episode

if TYPE_CHECKING:
    from cpartnr.llm.client import LLMClient
    from cpartnr.llm.options import LLMOptions
    from cpartnr.tasks.dataset import Dataset


ERRORS_LOG = "errors.log"
"""The run directory's log of episodes that raised: one traceback per failed task."""


@dataclass(frozen=True)
class SweepRequest:
    """Everything a sweep is asked to do; its :meth:`config` goes to run.json.

    ``workers``, ``save_events``, the executor and the Ray address are not part of the
    configuration: they change how fast a run goes and what it keeps, not its results.
    The shard is (``selection.shard``), but a resume or a merge leaves it out of the
    comparison (:mod:`cpartnr.runner.resume_key`).
    """

    split: str
    conditions: tuple[Condition, ...]
    robot: AgentSpec
    human: AgentSpec
    sim: SimConfig = field(default_factory=SimConfig)
    limit: int | None = None
    episode_ids: tuple[str, ...] = ()
    categories: tuple[str, ...] = ()
    save_events: bool = False
    workers: int = 1
    llm: LLMOptions | None = None
    """The run's LLMOptions when an agent is an LLM agent."""
    executor: str = "auto"
    """``auto`` (processes, or one async process for LLM agents) or ``ray``."""
    ray_address: str | None = None
    """The Ray cluster of the ``ray`` executor (None: a local instance of ``workers`` CPUs)."""
    ray_cpus: int | None = None
    """Actors on a Ray cluster (``--workers`` when given; None: one per CPU of the cluster)."""
    shard: ShardSpec | None = None
    """Only this shard of the selection (:mod:`cpartnr.runner.shard`)."""
    samples: int = 1
    """Plays of each (episode, condition), each with its own LLM sampling seed."""

    @classmethod
    def of(cls, cfg: SweepConfig, conditions: tuple[Condition, ...]) -> SweepRequest:
        """The request of validated sweep options (:mod:`cpartnr.runner.config`)."""
        run = cfg.run
        return cls(
            split=run.split,
            conditions=conditions,
            robot=AgentSpec(run.robot_kind, run.robot_options),
            human=AgentSpec(run.human_kind, run.human_options),
            sim=cfg.sim,
            limit=run.limit,
            episode_ids=run.episode_ids,
            categories=run.category_names,
            save_events=run.uses_llm if run.save_events is None else run.save_events,
            workers=run.workers or default_workers(),
            llm=cfg.llm,
            executor=run.executor,
            ray_address=run.ray_address,
            ray_cpus=run.workers,
            shard=None if run.shard is None else parse_shard(run.shard),
            samples=run.samples,
        )

    @property
    def uses_llm(self) -> bool:
        """Whether an LLM agent plays."""
        return "llm" in (self.robot.kind, self.human.kind)

    def kind_label(self, spec: AgentSpec, role: str = "robot") -> str:
        """How results name one agent kind (``llm:<model>`` for LLM agents, its own model)."""
        if spec.kind == "llm":
            model = getattr(self.llm, f"{role}_model", None) or getattr(self.llm, "model", None)
            return f"llm:{model or 'unknown'}"
        return spec.kind

    @property
    def label(self) -> str:
        """The results' ``agents`` field (``llm:a+llm:b`` when the agents' models differ)."""
        return agents_label(
            self.kind_label(self.robot, "robot"), self.kind_label(self.human, "human")
        )

    def agent_llm(self) -> dict[str, LLMOptions]:
        """Agent id -> that LLM agent's own options (only the agents that are LLM agents)."""
        from cpartnr.protocol.agent import HUMAN, ROBOT

        llm = self.llm
        if llm is None:
            return {}
        roles: tuple[tuple[str, AgentSpec, Literal["robot", "human"]], ...] = (
            (ROBOT, self.robot, "robot"),
            (HUMAN, self.human, "human"),
        )
        return {a: llm.for_role(role) for a, spec, role in roles if spec.kind == "llm"}

    def config(self) -> JSONObject:
        """The configuration that run.json records and a resume must repeat."""
        llm = None if self.llm is None else self.llm.model_dump(mode="json")
        config: JSONObject = jsonable(
            {
                "split": self.split,
                "selection": {
                    "limit": self.limit,
                    "episodes": list(self.episode_ids),
                    "categories": list(self.categories),
                    "shard": None if self.shard is None else str(self.shard),
                },
                "conditions": list(self.conditions),
                "agents": {
                    "label": self.label,
                    "robot": {"kind": self.robot.kind, "options": dict(self.robot.options)},
                    "human": {"kind": self.human.kind, "options": dict(self.human.options)},
                },
                "sim": self.sim.model_dump(exclude={"condition"}),
                "llm": llm,
            }
        )
        if self.llm is not None:
            from cpartnr.agents.llm.prompt import PromptSet

            pack = PromptSet.load(self.llm.prompts_dir, self.llm.prompt_hints)
            as_object(config["llm"])["prompt_pack"] = {"name": pack.name, "sha256": pack.sha256}
        if self.samples > 1:
            # Only then: run directories of one sample resume with the key they were made with.
            config["samples"] = self.samples
        return config


@dataclass
class SweepStats:
    """What one sweep call did."""

    total: int
    skipped: int
    ran: int = 0
    successes: int = 0
    errors: int = 0
    wall_s: float = 0.0
    token_methods: tuple[str, ...] = ()
    """How the LLM clients counted prompt tokens (``client.tokens.method``; none: unused)."""

    @property
    def rate(self) -> float:
        """Episodes per second of wall time."""
        return self.ran / self.wall_s if self.wall_s > 0 else 0.0


def options_record(request: SweepRequest, options: SweepConfig | None) -> dict[str, object]:
    """Every option in force, for run.json's ``options`` (also those a resume may change)."""
    run = options.run.model_dump() if options is not None else {}
    run.update(workers=request.workers, save_events=request.save_events)
    shard = None if request.shard is None else str(request.shard)
    run.update(executor=request.executor, ray_address=request.ray_address, shard=shard)
    llm = None if request.llm is None else request.llm.model_dump(mode="json")
    record: dict[str, object] = jsonable({"run": run, "sim": request.sim.model_dump(), "llm": llm})
    return record


def check_specs(request: SweepRequest) -> None:
    """Check both agents' options against their factories (names, then annotated types).

    Raises:
        CpartnrError: an option a factory does not take, or a value of the wrong type.
    """
    from cpartnr.agents import registry
    from cpartnr.protocol.agent import HUMAN, ROBOT
    from cpartnr.runner.episode import supplied_options

    for agent_id, spec in ((ROBOT, request.robot), (HUMAN, request.human)):
        supplied = supplied_options(spec.kind)
        registry.check_options(spec.kind, spec.options, supplied, agent_id)


def select_episodes(
    episodes: Sequence[Episode],
    limit: int | None = None,
    episode_ids: Sequence[str] = (),
    categories: Sequence[str] = (),
) -> list[Episode]:
    """The episodes a sweep covers: by id, then by category (any of), then the first ``limit``.

    Raises:
        UnknownNameError: an episode id or a category that does not exist.
        CpartnrError: nothing is left to run.
    """
    chosen = list(episodes)
    if episode_ids:
        by_id = {e.episode_id: e for e in chosen}
        missing = [i for i in episode_ids if i not in by_id]
        if missing:
            raise UnknownNameError(f"no episode {missing[0]!r} in the dataset")
        chosen = [by_id[i] for i in dict.fromkeys(episode_ids)]
    if categories:
        bad = [c for c in categories if c not in CATEGORIES]
        if bad:
            raise UnknownNameError(
                f"unknown category {bad[0]!r}; known categories: {', '.join(CATEGORIES)}"
            )
        chosen = [e for e in chosen if set(e.categories) & set(categories)]
    if limit is not None:
        chosen = chosen[:limit]
    if not chosen:
        raise CpartnrError("the selection (--episodes, --categories, --limit) leaves no episode")
    return chosen


def plan_tasks(
    episodes: Sequence[Episode], conditions: Sequence[Condition], samples: int = 1
) -> list[Task]:
    """Every (episode, condition[, sample]), episode-major so conditions stay paired.

    With one sample, tasks carry no sample index (their lines no ``sample`` field).
    """
    if samples <= 1:
        return [Task(e.episode_id, c) for e in episodes for c in conditions]
    return [Task(e.episode_id, c, k) for e in episodes for k in range(samples) for c in conditions]


def default_workers() -> int:
    """The number of cores."""
    return os.cpu_count() or 1


def make_executor(
    request: SweepRequest,
    episodes: Sequence[Episode],
    dataset: Dataset,
    run_id: str,
    events_dir: Path | None,
    tasks: int,
    clients: list[LLMClient] | None = None,
) -> Executor:
    """The executor for this sweep: async for LLM agents, processes for scripted ones.

    ``executor="ray"``: Ray actors (not for a sweep with nothing left to run, which need
    not wait for Ray to start). ``clients`` collects each LLM agent's client (for the
    summary's token counting).
    """
    if request.executor == "ray" and tasks > 0:
        from cpartnr.runner.ray_executor import ray_executor_for

        cpus = request.workers if request.ray_address is None else request.ray_cpus
        address = request.ray_address
        return ray_executor_for(
            request, episodes, run_id, events_dir, address=address, num_cpus=cpus
        )
    scenes = dataset.scenes
    by_id = {e.episode_id: e for e in episodes}
    # A person (the browser kind) plays one episode at a time, in this process.
    person = "browser" in (request.robot.kind, request.human.kind)
    label = request.label

    def runner(resources: AgentResources | None = None) -> GuardedRunner:
        from cpartnr.agents.policy.goals import GoalCache

        # Built in each worker: one cache of compiled subgoals per process.
        shared = dataclasses.replace(resources or AgentResources(), goal_cache=GoalCache())
        make = registry_factory(request.robot, request.human, shared)
        return GuardedRunner(
            EpisodeRunner(scenes, by_id, request.sim, make, run_id, label, events_dir)
        )

    llm = request.llm
    if request.uses_llm and llm is not None:
        from cpartnr.llm.client import open_llm

        def llm_runner(shared: object) -> GuardedRunner:
            from cpartnr.llm.client import LLMClient

            assert isinstance(shared, LLMClient), "the sweep's context yields its client"
            client = shared
            # Each LLM agent sees the shared client through its own model and sampling.
            roles = _with_roles(request.agent_llm())
            views = {agent: client.view(**llm.role_overrides(role)) for agent, _, role in roles}
            own = {agent: {"client": views[agent], "options": opts} for agent, opts, _ in roles}
            if clients is not None:
                clients.extend(views.values())
            return runner(AgentResources(client, llm, per_agent=own))

        in_flight = 1 if person else llm.max_in_flight
        return AsyncExecutor(llm_runner, in_flight, context=lambda: open_llm(llm))
    if person:
        return InlineExecutor(runner)
    if request.workers <= 1 or tasks < 2 * request.workers or not ProcessExecutor.available():
        return InlineExecutor(runner)
    return ProcessExecutor(runner, request.workers)


def _with_roles(
    agents: dict[str, LLMOptions],
) -> list[tuple[str, LLMOptions, Literal["robot", "human"]]]:
    """(agent id, options, role) of the LLM agents."""
    from cpartnr.protocol.agent import ROBOT

    return [(a, o, "robot" if a == ROBOT else "human") for a, o in agents.items()]


async def drive(
    executor: Executor, tasks: Sequence[Task], rundir: RunDir, progress: Progress, stats: SweepStats
) -> SweepStats:
    """Run the tasks, appending each result line to the run directory as it arrives."""
    started = time.perf_counter()
    progress.begin(stats.total, stats.skipped)
    try:
        async for finished in executor.results(tasks):
            rundir.append(finished.line)
            if finished.log is not None:
                with (rundir.path / ERRORS_LOG).open("a", encoding="utf-8") as log:
                    log.write(finished.log.rstrip("\n") + "\n")
            stats.ran += 1
            stats.successes += int(finished.success)
            stats.errors += int(not finished.ok)
            progress.advance(finished)
    finally:
        stats.wall_s = time.perf_counter() - started
        progress.end()
    return stats


@dataclass
class SweepOutcome:
    """A finished sweep call: where it wrote, and what it did."""

    path: Path
    stats: SweepStats
    episodes: list[Episode]
    request: SweepRequest | None = None


def sweep(
    request: SweepRequest,
    out: Path | str,
    *,
    resume: bool = False,
    command: Sequence[str] = (),
    progress: Progress | None = None,
    options: SweepConfig | None = None,
) -> SweepOutcome:
    """Run a sweep into ``out`` (or finish it, with ``resume``).

    ``options``, the options the request was made of, go to run.json's ``options``.

    Raises:
        RunLockedError: another sweep is writing ``out``.
    """
    from cpartnr.tasks.dataset import dataset_checksum, load_dataset

    if request.uses_llm:
        from cpartnr.llm.preflight import preflight

        preflight(request.agent_llm().values())  # first: fast, and before anything is written
    check_specs(request)  # the agents' options, before anything is written
    dataset = load_dataset(request.split)
    episodes = select_episodes(
        dataset.episodes, request.limit, request.episode_ids, request.categories
    )
    episodes = select_shard(episodes, request.shard)
    checksum = dataset_checksum(request.split)
    # One writer per run directory: a second sweep on it is refused before it reads anything.
    with (
        no_half_run(Path(out)),
        RunLock(out),
        RunDir.open(
            out,
            request.config(),
            resume=resume,
            dataset_checksum=checksum,
            command=command,
            options=options_record(request, options),
        ) as rundir,
    ):
        finished = rundir.finished()
        planned = plan_tasks(episodes, request.conditions, request.samples)
        label = request.label
        todo = [t for t in planned if t.key(label) not in finished]
        stats = SweepStats(total=len(planned), skipped=len(planned) - len(todo))
        events = rundir.events_dir if request.save_events else None
        if events is not None:
            from cpartnr.io import inside

            # Before any worker starts: a link planted in the run directory is refused here.
            for condition in request.conditions:
                inside(rundir.path, events.name, condition)
            scenes = {e.scene_id: dataset.scene_of(e) for e in episodes}
            save_dataset(rundir.path, scenes.values(), episodes)
        clients: list[LLMClient] = []
        executor = make_executor(
            request, episodes, dataset, rundir.run_id, events, len(todo), clients
        )
        play(executor, todo, rundir, progress or NullProgress(), stats, clients)
    return SweepOutcome(rundir.path, stats, episodes, request)


def play(
    executor: Executor,
    todo: Sequence[Task],
    rundir: RunDir,
    progress: Progress,
    stats: SweepStats,
    clients: Sequence[LLMClient] = (),
) -> None:
    """Start the executor, drive it to the end (or to Ctrl-C), and close it.

    Raises:
        SweepInterrupted: a Ctrl-C stopped it (every line written before is kept).
    """
    with frozen_heap(), Interrupts(executor) as interrupts:
        executor.start()
        try:
            asyncio.run(interrupts.run(drive(executor, todo, rundir, progress, stats)))
        except asyncio.CancelledError:
            if not interrupts.count:
                raise
        finally:
            if interrupts.count:
                kill = getattr(executor, "kill", None)
                if kill is not None:
                    kill()  # Ctrl-C: no waiting for episodes in flight
            executor.close()
            methods = (c.tokens.method for c in clients if c.tokens.method)
            stats.token_methods = tuple(sorted(set(methods)))
        if interrupts.count:
            raise SweepInterrupted(rundir.path, stats)


def run_sweep(
    command: str,
    conditions: tuple[Condition, ...],
    cfg: SweepConfig,
    *,
    argv: Sequence[str] = (),
    progress: Progress | None = None,
) -> SweepOutcome:
    """``run`` and ``ablate``: the sweep of validated options into ``--out``.

    Args:
        command: the command's name (the default run directory is ``runs/<command>-<time>``).
        conditions: the conditions to play.
        cfg: the validated options.
        argv: the command line, for run.json.
        progress: what shows the progress.
    """
    request = SweepRequest.of(cfg, conditions)
    out = cfg.run.out or Path("runs") / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}"
    return sweep(request, out, resume=cfg.run.resume, command=argv, progress=progress, options=cfg)
