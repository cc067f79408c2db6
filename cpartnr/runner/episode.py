"""One episode end to end: agents and engine in, one ``results.jsonl`` record out.

:func:`run_one` plays an episode with the engine and turns its metrics (semantics.md,
"Metrics of one episode") into a :class:`~cpartnr.runner.records.ResultRecord`
(:meth:`~cpartnr.runner.records.ResultRecord.of_episode`, which names no metric).
:class:`EpisodeRunner` does that for a whole sweep in one process: it holds the dataset,
one shared geometry per scene and one config per condition, and makes fresh agents for
every episode.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, ConfigDict, Field

from cpartnr.protocol.agent import HUMAN, ROBOT, Agent
from cpartnr.protocol.conditions import Condition, is_condition
from cpartnr.runner.records import ResultKey, ResultRecord
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.events import EventLog
from cpartnr.tasks.models import Episode

if TYPE_CHECKING:
    from cpartnr.agents.policy.goals import GoalCache
    from cpartnr.llm.client import LLMClient
    from cpartnr.llm.options import LLMOptions
    from cpartnr.sim.outcome import EpisodeOutcome

AgentFactory = Callable[..., dict[str, Agent]]
"""Makes a fresh pair of agents (``agent_0``, ``agent_1``) for one episode; LLM agents take
the episode's ``sample`` index (the seed of their sampling) when it is given."""


@dataclass(frozen=True)
class AgentSpec:
    """An agent kind of the registry and its options (picklable for scripted kinds)."""

    kind: str
    options: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class AgentResources:
    """What the agents of one process share, handed to their factories by :func:`build_agents`.

    Attributes:
        client: the run's LLM client (None without LLM agents).
        llm: its options (``list_states`` among them).
        per_agent: by agent id, options that replace the shared ones for that agent
            (its own view of the client with its own model and sampling).
        goal_cache: the scripted agents' cache of compiled subgoals (one per process).
    """

    client: LLMClient | None = None
    llm: LLMOptions | None = None
    per_agent: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    goal_cache: GoalCache | None = None

    def supplied(self, kind: str) -> dict[str, object]:
        """The options these resources give a factory of ``kind``, by parameter name.

        The one place that says what the runner supplies: :func:`supplied_options` (the
        names users cannot set) is read from it.
        """
        if kind == "llm":
            listed = self.llm is not None and self.llm.list_states
            return {"client": self.client, "options": self.llm, "list_states": listed}
        if kind == "scripted":
            return {"goal_cache": self.goal_cache}
        return {}

    def options_for(self, kind: str, agent_id: str) -> dict[str, object]:
        """The options the runner supplies to one agent's factory, then the agent's own."""
        held = self.client if kind == "llm" else self.goal_cache if kind == "scripted" else None
        shared = self.supplied(kind) if held is not None else {}
        return {**shared, **self.per_agent.get(agent_id, {})}


def supplied_options(kind: str) -> tuple[str, ...]:
    """The parameters of a ``kind`` factory that the runner supplies (users cannot set them)."""
    return tuple(AgentResources().supplied(kind))


def build_agents(
    robot: AgentSpec,
    human: AgentSpec,
    resources: AgentResources | None = None,
    sample: int | None = None,
) -> dict[str, Agent]:
    """A fresh pair of agents from the registry: each spec's options over the resources'.

    ``sample`` goes to LLM agents as their ``sample_index`` (the seed of their sampling).
    """
    from cpartnr.agents import registry

    found = resources or AgentResources()
    agents: dict[str, Agent] = {}
    for agent_id, spec in ((ROBOT, robot), (HUMAN, human)):
        options = {**found.options_for(spec.kind, agent_id), **spec.options}
        if sample is not None and spec.kind == "llm":
            options["sample_index"] = sample
        agents[agent_id] = registry.make(spec.kind, agent_id, **options)
    return agents


def agents_label(robot: str, human: str) -> str:
    """The results' ``agents`` field: one kind, or ``robot+human`` for a mix."""
    return robot if robot == human else f"{robot}+{human}"


class RegistryAgents:
    """An :data:`AgentFactory` of registry kinds: two specs and the resources they share.

    :class:`EpisodeRunner` plays its episodes as specs (:class:`EpisodeSpec`, :func:`run_spec`);
    called, it makes a pair with :func:`build_agents` (its ``sample`` passed on).
    """

    def __init__(
        self, robot: AgentSpec, human: AgentSpec, resources: AgentResources | None = None
    ) -> None:
        self.robot = robot
        self.human = human
        self.resources = resources

    def __call__(self, sample: int | None = None) -> dict[str, Agent]:
        """A fresh pair (``sample``: the LLM agents' sampling seed)."""
        return build_agents(self.robot, self.human, self.resources, sample)

    def spec(self, episode_id: str, sim: SimConfig, sample: int | None = None) -> EpisodeSpec:
        """The spec of one episode played by these agents under these options."""
        return EpisodeSpec(
            episode_id=episode_id, sim=sim, robot=self.robot, human=self.human, sample=sample
        )


def registry_factory(
    robot: AgentSpec, human: AgentSpec, resources: AgentResources | None = None
) -> RegistryAgents:
    """A factory that makes both agents with :func:`build_agents` (its ``sample`` passed on)."""
    return RegistryAgents(robot, human, resources)


class EpisodeSpec(BaseModel):
    """One episode to play, frozen and validated: which, under which options, by whom.

    The fork executor, Ray, the API and the environments can all play from it; the
    simulator options carry the condition and the seed.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    episode_id: str
    sim: SimConfig
    robot: AgentSpec = AgentSpec("scripted")
    human: AgentSpec = AgentSpec("scripted")
    sample: int | None = Field(default=None, ge=0)

    @property
    def condition(self) -> Condition:
        """The condition the episode is played under."""
        return self.sim.condition

    @property
    def seed(self) -> int:
        """The episode's seed (message-loss draws)."""
        return self.sim.seed


async def play_spec(
    spec: EpisodeSpec,
    scene: Scene,
    episode: Episode,
    resources: AgentResources | None = None,
    *,
    geometry: Geometry | None = None,
    record_events: bool = True,
) -> EpisodeOutcome:
    """Play the episode a spec names (``episode`` is its episode) with agents built for it."""
    from cpartnr.sim.engine import run_episode

    if episode.episode_id != spec.episode_id:
        raise ValueError(f"the spec plays {spec.episode_id}, not {episode.episode_id}")
    agents = build_agents(spec.robot, spec.human, resources, spec.sample)
    return await run_episode(
        scene, episode, agents, spec.sim, geometry=geometry, record_events=record_events
    )


async def run_spec(
    spec: EpisodeSpec,
    scene: Scene,
    episode: Episode,
    resources: AgentResources | None = None,
    *,
    run_id: str,
    label: str | None = None,
    geometry: Geometry | None = None,
    record_events: bool = False,
) -> tuple[ResultRecord, EventLog | None]:
    """:func:`run_one` of the episode a spec names, with agents built for it."""
    if episode.episode_id != spec.episode_id:
        raise ValueError(f"the spec plays {spec.episode_id}, not {episode.episode_id}")
    agents = build_agents(spec.robot, spec.human, resources, spec.sample)
    return await run_one(
        scene,
        episode,
        agents,
        spec.sim,
        run_id=run_id,
        label=label,
        geometry=geometry,
        record_events=record_events,
        sample=spec.sample,
    )


async def run_one(
    scene: Scene,
    episode: Episode,
    agents: Mapping[str, Agent],
    config: SimConfig,
    *,
    run_id: str,
    label: str | None = None,
    geometry: Geometry | None = None,
    record_events: bool = False,
    sample: int | None = None,
) -> tuple[ResultRecord, EventLog | None]:
    """Play one episode and return its result record (and its event log if recorded).

    Args:
        scene: the house.
        episode: the task.
        agents: ``agent_0`` and ``agent_1``.
        config: the episode's options (its ``condition`` is the record's).
        run_id: the run directory's id.
        label: the ``agents`` field (default: from the agents' kinds, robot first).
        geometry: the scene's shared geometry.
        record_events: keep and return the typed event log.
        sample: the sample index of a sweep of several samples (None: no ``sample`` field).
    """
    from cpartnr.sim.engine import run_episode

    started = time.perf_counter()
    outcome = await run_episode(
        scene, episode, agents, config, geometry=geometry, record_events=record_events
    )
    wall = time.perf_counter() - started
    record = ResultRecord.of_episode(
        outcome.metrics,
        usage=[a.usage() for a in agents.values()],
        wall_s=round(wall, 6),
        run_id=run_id,
        episode_id=episode.episode_id,
        scene_id=episode.scene_id,
        condition=config.condition,
        agents=label or _label_of(agents),
        categories=list(episode.categories),
        sample=sample,
        status=outcome.status,
        error=outcome.error,
    )
    return record, (outcome.events if record_events else None)


def _label_of(agents: Mapping[str, Agent]) -> str:
    """The label from the agents' kinds; an agent nobody plays takes its partner's kind."""
    robot, human = agents.get(ROBOT), agents.get(HUMAN)
    kinds = [a.kind for a in (robot, human) if a is not None]
    if not kinds:
        return "idle"
    return agents_label(kinds[0], kinds[-1])


TaskCondition = Condition | Literal["oracle"]
"""A task's condition: one of the experiment's, or ``oracle`` for the oracle's plans."""


@dataclass(frozen=True)
class Task:
    """One unit of a sweep: an episode under a condition (one sample of it, with samples)."""

    episode_id: str
    condition: TaskCondition
    sample: int | None = None

    def key(self, label: str) -> ResultKey:
        """Its result line's key with this ``agents`` label (see ``ResultRecord.key``)."""
        if self.sample is None:
            return (self.episode_id, self.condition, label)
        return (self.episode_id, self.condition, label, self.sample)


@dataclass(frozen=True)
class Finished:
    """A finished task as the sweep driver needs it: the line to write, and its headline."""

    key: ResultKey
    line: str
    success: bool
    ok: bool
    log: str | None = None
    """Text for the run's ``errors.log`` (the traceback of an agent that raised)."""


class EpisodeRunner:
    """Runs the tasks of one sweep in one process (scenes, geometries, configs cached).

    Args:
        scenes: the dataset's scenes by id.
        episodes: its episodes by id.
        base: the sweep's options (``condition`` is set per task).
        make_agents: a fresh agent pair per episode.
        run_id: the run's id (in every record).
        label: the records' ``agents`` field (None: from the agents' kinds).
        events_dir: where to write ``<condition>/<episode_id>.jsonl`` (None: no logs).
    """

    def __init__(
        self,
        scenes: Mapping[str, Scene],
        episodes: Mapping[str, Episode],
        base: SimConfig,
        make_agents: AgentFactory,
        run_id: str,
        label: str | None = None,
        events_dir: Path | None = None,
    ) -> None:
        self.scenes = scenes
        self.episodes = episodes
        self.base = base
        self.make_agents = make_agents
        self.run_id = run_id
        self.label = label
        self.events_dir = events_dir
        self._geometry: dict[str, Geometry] = {}
        self._configs: dict[str, SimConfig] = {}

    def geometry(self, scene: Scene) -> Geometry:
        """The scene's shared geometry (paths are memoised across its episodes)."""
        found = self._geometry.get(scene.scene_id)
        if found is None:
            from cpartnr.sim.runtime import SceneGeometry

            found = SceneGeometry(scene)
            self._geometry[scene.scene_id] = found
        return found

    def config(self, condition: Condition) -> SimConfig:
        """The sweep's options with this condition (validated: :meth:`SimConfig.replace`)."""
        found = self._configs.get(condition)
        if found is None:
            found = self.base.replace(condition=condition)
            self._configs[condition] = found
        return found

    async def run(self, task: Task) -> Finished:
        """Play one task; write its event log if asked; return its line."""
        if not is_condition(task.condition):
            raise ValueError(f"an episode runner plays conditions, not {task.condition!r}")
        episode = self.episodes[task.episode_id]
        scene = self.scenes[episode.scene_id]
        make, sim, geometry = self.make_agents, self.config(task.condition), self.geometry(scene)
        recording = self.events_dir is not None
        if isinstance(make, RegistryAgents):  # the executors' agents: played as a spec
            spec = make.spec(task.episode_id, sim, task.sample)
            record, events = await run_spec(
                spec, scene, episode, make.resources, run_id=self.run_id, label=self.label,
                geometry=geometry, record_events=recording,
            )  # fmt: skip
        else:
            record, events = await run_one(
                scene, episode, make() if task.sample is None else make(task.sample), sim,
                run_id=self.run_id, label=self.label, geometry=geometry,
                record_events=recording, sample=task.sample,
            )  # fmt: skip
        if events is not None and self.events_dir is not None:
            write_events(self.events_dir, task, events)
        return Finished(record.key, record.model_dump_json(), record.success, record.status == "ok")


def write_events(events_dir: Path, task: Task, events: EventLog) -> Path:
    """Write an episode's event log atomically (a kill leaves no half file)."""
    from cpartnr.io import inside, write_atomic

    # Sample 0 keeps the plain name, so the viewer and the report find it as before.
    name = f"{task.episode_id}.sample{task.sample}" if task.sample else task.episode_id
    # Checked inside the run directory (events_dir's parent): a link planted there is refused.
    path = inside(events_dir.parent, events_dir.name, task.condition, f"{name}.jsonl")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, events.to_jsonl(), sync=False)  # as before: no fsync per episode
    return path
