"""Shared workloads of the benchmarks: the val split, scripted episodes, and their replays.

A :class:`Workload` loads the val split once and builds one shared
:class:`~cpartnr.sim.runtime.SceneGeometry` per scene and one validated
:class:`~cpartnr.sim.config.SimConfig` per condition, as a sweep does. The decision
benchmark needs agents that answer at once, so :func:`record` plays episodes with the
scripted pair and keeps every :class:`~cpartnr.protocol.actions.Action` they returned;
:class:`ReplayAgent` then answers with those same actions (the engine is deterministic,
so the replay walks the same trajectory) while a :class:`DecisionClock` notes when each
decision is asked for and answered.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

from cpartnr.agents.registry import make
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AGENT_IDS, Agent, AgentUsage, EpisodeView, Observation
from cpartnr.scene.models import Scene
from cpartnr.sim.config import CONDITIONS, Condition, SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.sim.outcome import EpisodeOutcome
from cpartnr.sim.runtime import SceneGeometry
from cpartnr.tasks.dataset import load_dataset
from cpartnr.tasks.models import Episode

Job = tuple[Episode, Condition]
"""One episode in one condition."""


@dataclass
class Workload:
    """The val split ready to run: scenes, episodes, shared geometries and configs."""

    scenes: dict[str, Scene]
    episodes: list[Episode]
    geometries: dict[str, SceneGeometry]
    configs: dict[str, SimConfig]

    @classmethod
    def of(cls, scenes: dict[str, Scene], episodes: Sequence[Episode]) -> Workload:
        """A workload over given scenes and episodes (one geometry per scene)."""
        geometries = {sid: SceneGeometry(scene) for sid, scene in scenes.items()}
        configs: dict[str, SimConfig] = {c: SimConfig(condition=c) for c in CONDITIONS}
        return cls(dict(scenes), list(episodes), geometries, configs)

    @classmethod
    def load(cls, split: str = "val") -> Workload:
        """Load a split (``val`` by default)."""
        dataset = load_dataset(split)
        return cls.of(dataset.scenes, dataset.episodes)

    def jobs(self, n: int) -> list[Job]:
        """The first ``n`` (episode, condition) pairs: each episode in the five conditions."""
        return list(_cycle(self.episodes, n))

    async def run(
        self, episode: Episode, condition: str, agents: dict[str, Agent], record_events: bool
    ) -> EpisodeOutcome:
        """Play one episode with the given agents on the shared geometry."""
        return await run_episode(
            self.scenes[episode.scene_id],
            episode,
            agents,
            self.configs[condition],
            geometry=self.geometries[episode.scene_id],
            record_events=record_events,
        )


def _cycle(episodes: Sequence[Episode], n: int) -> Iterator[Job]:
    count = 0
    while count < n:
        for episode in episodes:
            for condition in CONDITIONS:
                if count >= n:
                    return
                yield episode, condition
                count += 1


def scripted_pair() -> dict[str, Agent]:
    """A fresh robot and human of kind ``scripted``."""
    return {agent_id: make("scripted", agent_id) for agent_id in AGENT_IDS}


def decisions(outcome: EpisodeOutcome) -> int:
    """Planning cycles of both agents in one episode."""
    return sum(outcome.metrics.planning_cycles.values())


class _Recorder:
    """Wraps an agent and keeps every action it returns."""

    def __init__(self, inner: Agent) -> None:
        self.inner = inner
        self.kind = inner.kind
        self.actions: list[Action] = []

    def reset(self, view: EpisodeView) -> None:
        self.inner.reset(view)

    async def act(self, observation: Observation) -> Action:
        action = await self.inner.act(observation)
        self.actions.append(action)
        return action

    def usage(self) -> AgentUsage:
        return self.inner.usage()


@dataclass(frozen=True)
class Recorded:
    """One scripted episode: its job, each agent's actions, and its step count."""

    episode: Episode
    condition: str
    actions: dict[str, tuple[Action, ...]]
    sim_steps: int
    decisions: int


async def record(workload: Workload, jobs: Sequence[Job]) -> list[Recorded]:
    """Play each job with the scripted pair and keep what they decided."""
    out: list[Recorded] = []
    for episode, condition in jobs:
        recorders = {aid: _Recorder(agent) for aid, agent in scripted_pair().items()}
        agents: dict[str, Agent] = dict(recorders)
        outcome = await workload.run(episode, condition, agents, record_events=False)
        actions = {aid: tuple(r.actions) for aid, r in recorders.items()}
        out.append(
            Recorded(episode, condition, actions, outcome.metrics.sim_steps, decisions(outcome))
        )
    return out


@dataclass
class DecisionClock:
    """Notes the engine's time between decisions (``perf_counter_ns``).

    ``start`` opens an episode; each ``asked`` / ``answered`` pair brackets one agent's
    ``act``; ``stop`` closes the episode. The time before a decision (since the previous
    answer, or the episode's start) is that decision's engine overhead; the tail after
    the last answer is added to the last decision, so an episode's overheads add up to
    its wall time less the time spent inside ``act``.
    """

    samples_ns: list[int] = field(default_factory=list)
    now: Callable[[], int] = time.perf_counter_ns
    _mark: int = 0

    def start(self) -> None:
        """An episode begins."""
        self._mark = self.now()

    def asked(self) -> None:
        """The engine asks an agent to act."""
        self.samples_ns.append(self.now() - self._mark)

    def answered(self) -> None:
        """The agent has answered."""
        self._mark = self.now()

    def stop(self) -> None:
        """The episode has ended."""
        tail = self.now() - self._mark
        if self.samples_ns:
            self.samples_ns[-1] += tail


class ReplayAgent:
    """Answers at once with a recorded list of actions (``Done[]`` once it runs out)."""

    kind = "replay"

    def __init__(self, actions: Sequence[Action], clock: DecisionClock | None = None) -> None:
        self.actions = tuple(actions)
        self.clock = clock
        self._next = 0

    def reset(self, view: EpisodeView) -> None:
        """Start from the first action."""
        self._next = 0

    async def act(self, observation: Observation) -> Action:
        """The next recorded action."""
        clock = self.clock
        if clock is not None:
            clock.asked()
        if self._next < len(self.actions):
            action = self.actions[self._next]
            self._next += 1
        else:
            action = Action.call("Done")
        if clock is not None:
            clock.answered()
        return action

    def usage(self) -> AgentUsage:
        """No LLM."""
        return AgentUsage()


async def replay(
    workload: Workload,
    recorded: Sequence[Recorded],
    clock: DecisionClock | None,
    record_events: bool,
) -> int:
    """Replay recorded episodes; returns their decisions (checks each walks the same path).

    Raises:
        RuntimeError: a replay ended at another step than its recording (the engine
            would then not be deterministic, and the figure would measure another workload).
    """
    total = 0
    for rec in recorded:
        agents: dict[str, Agent] = {
            aid: ReplayAgent(acts, clock) for aid, acts in rec.actions.items()
        }
        if clock is not None:
            clock.start()
        outcome = await workload.run(rec.episode, rec.condition, agents, record_events)
        if clock is not None:
            clock.stop()
        if outcome.metrics.sim_steps != rec.sim_steps or decisions(outcome) != rec.decisions:
            raise RuntimeError(
                f"replay of {rec.episode.episode_id}/{rec.condition} diverged from its recording"
            )
        total += rec.decisions
    return total
