"""The episode engine: one SimPy process per agent, stepped decision by decision.

Each agent is a SimPy process (:meth:`~cpartnr.sim.lives.Lives.life`). When its action
ends it looks around, builds its observation (result text, then the messages of its
inbox) and puts a decision request on the engine's list. :class:`Simulation` is the
engine you can step, as SimPy's ``Environment.run`` is built on ``step``:
:attr:`Simulation.pending` runs the clock until some request is waiting, collects every
request of that instant and returns them as :class:`Decision` s in agent-id order;
:meth:`Simulation.answer` gives one its action; once every decision of the instant has
its answer, the actions are handed back in agent-id order (ties go to agent_0, whose
action also starts first) and the clock runs on. :attr:`Simulation.done` says when it is
over, :meth:`Simulation.outcome` what it produced. A decision costs no sim time. The
episode ends when both agents are Done or at the step limit. The channel's machinery
(latency, inboxes, wake-ups, cuts, message records) is
:class:`~cpartnr.sim.delivery.Courier`'s.

:func:`run_episode` is that loop with agents: it awaits the ``act`` of every agent of an
instant at once (an LLM agent's call is awaited while other episodes run on), answers
them, and returns the outcome; the environments (:mod:`cpartnr.env`) answer from outside::

    sim = Simulation(scene, episode, config)
    while not sim.done:
        for decision in sim.pending:
            sim.answer(decision.agent_id, policy(decision.observation))
    outcome = sim.outcome()

Choices where docs/semantics.md leaves room (documented here, tested in ``tests/sim``):

- Preconditions are checked when an action starts; a skill's failed check costs one step,
  a call failure or parse error none. An in-place skill's effect happens at its start.
- ``Done[]`` takes no time; its :class:`ActionRecord` ends at the step a message wakes the
  agent (then its ``observation`` is the wake-up text), else at its start.
- A parse error's observation is the parser's text (no ``Unexpected failure!`` prefix);
  ``SendMessageTool`` takes no sim step and answers with the feedback text, an empty
  message with the preset's failure text (the original's has no prefix).
- An agent nobody plays (``agents`` of :func:`run_episode` lacks its id, or it is not
  among :class:`Simulation`'s ``players``) is Done from step 0; a message can wake it and
  the engine then answers ``Done[]`` for it (its decision is never pending). A capped
  agent (``SimConfig.capped``) is Done; a message can wake it, and it is capped again at
  its next call.
- Messages still in flight (``latency``) when both agents are Done are lost; a message
  that interrupts a Wait or Explore (``interrupt_on_message``) ends it with success, but
  never before the action's first step. An action runs in its agent's process, and the
  cut is that process's ``Process.interrupt``.
- Actions still running at the step limit are not listed in ``actions``.

``run_episode`` is the entry point with agents; ``play_episode`` is its synchronous twin.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Collection, Mapping, Sequence
from typing import NamedTuple, cast

import simpy

from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Agent, CallRecord, EpisodeView, LogsCalls, Observation
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.delivery import Courier
from cpartnr.sim.events import EventLog, NullEventLog
from cpartnr.sim.lives import Lives, Request, Slot
from cpartnr.sim.outcome import ActionRecord, EpisodeMetrics, EpisodeOutcome, MessageRecord
from cpartnr.sim.perception import reveal_all
from cpartnr.sim.runtime import Runtime, scene_geometry
from cpartnr.sim.tools import DONE_TOOL, tool_names, tool_specs
from cpartnr.tasks.evaluation import Evaluator
from cpartnr.tasks.models import Episode

__all__ = [
    "ActionRecord",
    "Decision",
    "EpisodeMetrics",
    "EpisodeOutcome",
    "MessageRecord",
    "Simulation",
    "play_episode",
    "run_episode",
]

Probe = Callable[[str, Runtime, str], None]


class Decision(NamedTuple):
    """An agent must act: its observation, at the instant of :attr:`Observation.step`."""

    agent_id: str
    observation: Observation


class Simulation(Lives):
    """One episode that the caller steps: pending decisions in, answers out, then the outcome.

    Args:
        scene: the house.
        episode: the task (its ``scene_id`` should be ``scene``'s).
        config: the episode's options.
        players: the agent ids whose decisions the caller answers (default: every agent
            of the episode); any other agent is Done from step 0 and, if a message wakes
            it, answers ``Done[]`` without being asked.
        geometry: the scene's geometry; pass one :class:`~cpartnr.sim.runtime.SceneGeometry`
            per scene to share its path cache across episodes.
        record_events: keep the typed event log (off in fast sweeps: the outcome's
            ``events`` is then an empty :class:`~cpartnr.sim.events.NullEventLog`).
        probe: a test hook called as ``probe(kind, runtime, agent)`` on every state change,
            look and decision.

    Nothing runs until :attr:`pending` or :attr:`done` is first read, so the players can
    be reset with :attr:`views` before the first look.
    """

    def __init__(
        self,
        scene: Scene,
        episode: Episode,
        config: SimConfig,
        *,
        players: Collection[str] | None = None,
        geometry: Geometry | None = None,
        record_events: bool = True,
        probe: Probe | None = None,
    ) -> None:
        self.env = simpy.Environment()
        self.config = config
        geo = scene_geometry(scene, geometry)
        self.rt = Runtime.create(self.env, scene, geo, episode, config)
        self.rt.probe = probe
        if config.perception.full_observability:
            reveal_all(self.rt)
        self.log: EventLog = EventLog() if record_events else NullEventLog()
        self.rt.log = self.log
        self.evaluator = Evaluator(episode, self.rt.state, rules=config.evaluation_rules)
        self.rt.on_change = self._on_change
        self.actions: list[ActionRecord] = []
        self.metrics = EpisodeMetrics()
        self.requests: list[Request] = []
        self.rt.asking = self.requests
        self.finished = False
        self.error: str | None = None
        self.rounds = 0
        """Decision rounds so far (the original's loop iterations, bounded like its steps)."""
        self.slots: dict[str, Slot] = {}
        self.views: dict[str, EpisodeView] = {}
        """What each played agent is told before the episode starts (its ``reset`` view)."""
        self.courier = Courier(self.rt, self.slots, self.log, self.metrics)
        self._batch: list[Request] = []
        self._decisions: tuple[Decision, ...] = ()
        """The played agents' decisions of ``_batch`` (the engine answers the others)."""
        self._left = 0
        """How many decisions of the instant still wait for the caller."""
        self._over = False
        self._outcome: EpisodeOutcome | None = None
        played = set(episode.agents if players is None else players)
        for agent_id in sorted(episode.agents):
            tools = frozenset(tool_names(agent_id, config.condition))
            slot = Slot(agent_id=agent_id, tools=tools, played=agent_id in played)
            self.slots[agent_id] = slot
            if slot.played:
                self.views[agent_id] = self._view(scene, geo, episode, agent_id)
            slot.process = self.env.process(self.life(slot, start_done=not slot.played))

    def _view(self, scene: Scene, geo: Geometry, episode: Episode, agent_id: str) -> EpisodeView:
        """What the agent is told before the episode starts."""
        return EpisodeView(
            episode_id=episode.episode_id,
            agent_id=agent_id,
            instruction=episode.instruction,
            evaluation=episode.evaluation,
            tools=tool_specs(agent_id, self.config.condition),
            condition=self.config.condition,
            scene=scene,
            geometry=geo,
            seed=self.config.seed,
        )

    def _on_change(self, actor: str, objects: tuple[str, ...]) -> None:
        """Score a change of the true state; log the propositions it satisfies."""
        step = self.rt.now
        for index in self.evaluator.update(self.rt.state, step, actor, objects):
            self.log.proposition_satisfied(step=step, index=index, actor=actor)

    # --- the stepping API -------------------------------------------------------------

    @property
    def pending(self) -> tuple[Decision, ...]:
        """The decisions waiting for an answer, in agent-id order (empty once done).

        Reading it runs the clock to the next instant at which a played agent decides,
        if no decision is waiting.
        """
        if not self._batch:
            self._settle()
        decisions = self._decisions
        if self._left == len(decisions):
            return decisions
        return tuple(d for d in decisions if self.slots[d.agent_id].waiting)

    @property
    def done(self) -> bool:
        """Whether the episode is over (both Done, the step limit, or a failure)."""
        self._settle()
        return self._over

    @property
    def now(self) -> int:
        """The current sim step."""
        return self.rt.now

    def percent_complete(self) -> float:
        """The share of the task done so far (the outcome's, once done)."""
        return float(self.evaluator.result().percent_complete)

    def answer(self, agent_id: str, action: Action, calls: Sequence[CallRecord] = ()) -> None:
        """Give a pending decision its action (and the model calls it cost, for the log).

        When the last decision of the instant has its answer, the actions are handed to
        the agents in agent-id order; the clock runs on at the next read of
        :attr:`pending` or :attr:`done`.

        Raises:
            ValueError: ``agent_id`` has no pending decision.
        """
        if not self._batch:
            self._settle()
        slot = self.slots.get(agent_id)
        if slot is None or not slot.waiting:
            raise ValueError(f"{agent_id} has no pending decision")
        slot.waiting = False
        slot.answer, slot.calls = action, calls
        self._left -= 1
        if not self._left:
            self._hand_back(len(self._batch))

    def fail(self, agent_id: str, error: str) -> None:
        """End the episode: the pending decision of ``agent_id`` failed (its infrastructure).

        The answers of the agents before it (in agent-id order) are handed back first; the
        outcome's ``error`` is ``"<agent_id>: <error>"``.

        Raises:
            ValueError: ``agent_id`` has no pending decision.
        """
        self._settle()
        index = next((i for i, r in enumerate(self._batch) if r[0].agent_id == agent_id), None)
        if index is None or not self.slots[agent_id].waiting:
            raise ValueError(f"{agent_id} has no pending decision")
        for slot, _, _ in self._batch:
            slot.waiting = False
        self._hand_back(index)
        self.slots[agent_id].cycles += 1
        self.error = f"{agent_id}: {error}"
        self._over = True

    def outcome(self) -> EpisodeOutcome:
        """Close the episode and gather its metrics (the same object on every call).

        Raises:
            RuntimeError: the episode is not over (:attr:`done` is False).
        """
        if self._outcome is None:
            if not self.done:
                raise RuntimeError("the episode is not over: answer its pending decisions")
            self._outcome = self._close()
        return self._outcome

    def _settle(self) -> None:
        """Run the clock until a decision waits for the caller, or the episode is over.

        Actions that take no step (sends, call failures) let agents decide again at the
        same instant; the original bounds its loop iterations by the step limit too (O
        evaluation/evaluation_runner.py:569, 626), so ``step_limit`` rounds of decisions
        end an episode as truncated even if the clock has not reached it.
        """
        if self._over or self._batch:
            return
        env, limit, requests = self.env, self.config.limits.step_limit, self.requests
        step, peek = env.step, env.peek
        while not self.finished:
            self.rounds += 1
            if self.rounds > limit:
                break
            while not requests:
                if self.finished or peek() >= limit:
                    self._over = True
                    return
                step()
            # Let every process due at this instant reach its decision (ties by agent id).
            while peek() == env.now:
                step()
            batch = sorted(requests, key=_by_agent) if len(requests) > 1 else list(requests)
            requests.clear()
            # The observations of this instant are fixed: both agents decide at once, and
            # their actions are handed back in agent-id order, so the log is the same as
            # one after the other.
            self._batch = batch
            decisions = []
            for slot, obs, _ in batch:
                if slot.played:
                    slot.waiting = True
                    decisions.append(Decision(slot.agent_id, obs))
                else:
                    slot.answer = Action.call(DONE_TOOL)
            if decisions:
                self._decisions = tuple(decisions)
                self._left = len(decisions)
                return
            self._hand_back(len(batch))
        self._over = True

    def _hand_back(self, count: int) -> None:
        """Hand the first ``count`` answers of the instant to their agents, in order."""
        batch = self._batch
        self._batch, self._decisions, self._left = [], (), 0
        for slot, _, request in batch if count == len(batch) else batch[:count]:
            action, calls = slot.answer, slot.calls
            if action is None:  # not answered before a failure (:meth:`fail`)
                continue
            slot.answer, slot.calls = None, ()
            slot.cycles += 1
            for call in calls:
                think = getattr(call, "think_s", None)
                if think is not None:  # a person's decision (the browser agent), not a model's
                    self.log.decision(step=self.rt.now, agent=slot.agent_id, think_s=think)
                    continue
                self.log.llm_call(
                    step=self.rt.now, agent=slot.agent_id, prompt=call.prompt, output=call.output,
                    prompt_tokens=call.prompt_tokens, completion_tokens=call.completion_tokens,
                    latency_s=call.latency_s,
                    history_cut=getattr(call, "history_cut", None) is not None,
                )  # fmt: skip
            request.succeed(action)

    def _close(self) -> EpisodeOutcome:
        """Close the episode and gather its metrics."""
        m = self.metrics
        ended = self.finished or self.error is not None
        by_clock = not ended and self.rounds <= self.config.limits.step_limit
        m.sim_steps = self.config.limits.step_limit if by_clock else self.rt.now
        m.truncated = not ended
        m.planning_cycles = {a: s.cycles for a, s in self.slots.items()}
        result = self.evaluator.result()
        m.success = result.success and self.error is None
        m.percent_complete = result.percent_complete
        m.robot_share = result.robot_share
        self.log.episode_ended(
            step=m.sim_steps,
            success=m.success,
            percent_complete=m.percent_complete,
            sim_steps=m.sim_steps,
            truncated=m.truncated,
        )
        return EpisodeOutcome(
            episode_id=self.rt.episode.episode_id,
            condition=self.config.condition,
            actions=[a for a in self.actions if a.ended],
            messages=self.courier.messages,
            metrics=m,
            events=self.log,
            final_state=self.rt.state,
            world_graphs=self.rt.graphs,
            error=self.error,
        )


def _by_agent(request: Request) -> str:
    return request[0].agent_id


async def _decide(acts: Sequence[Awaitable[Action]]) -> list[Action | BaseException]:
    """The agents' decisions of one instant, in the order asked; a failure is its exception.

    One decision is awaited directly (a task per lone decision costs scripted sweeps time).
    """
    if len(acts) == 1:
        try:
            return [await acts[0]]
        except Exception as exc:  # handed back like gather's, so one path handles both
            return [exc]
    return list(await asyncio.gather(*acts, return_exceptions=True))


async def run_episode(
    scene: Scene,
    episode: Episode,
    agents: Mapping[str, Agent],
    config: SimConfig,
    *,
    geometry: Geometry | None = None,
    record_events: bool = True,
    probe: Probe | None = None,
) -> EpisodeOutcome:
    """Play one episode with the given agents and return everything it produced.

    The loop of the module docstring: each instant's decisions are awaited at once (an
    LLM agent's calls are in flight together) and answered in agent-id order.

    Args:
        scene: the house.
        episode: the task (its ``scene_id`` should be ``scene``'s).
        agents: the agents by id (``agent_0`` robot, ``agent_1`` human); an id without an
            agent is Done from the start (a message may wake it; it then answers Done).
        config: the episode's options.
        geometry: the scene's geometry (see :class:`Simulation`).
        record_events: keep the typed event log.
        probe: a test hook (see :class:`Simulation`).

    Returns:
        The outcome; ``outcome.error`` is set if an agent's ``act`` raised an
        :class:`~cpartnr.errors.InfrastructureError` (any other exception propagates).
    """
    sim = Simulation(
        scene, episode, config, players=agents.keys(), geometry=geometry,
        record_events=record_events, probe=probe,
    )  # fmt: skip
    for agent_id, view in sim.views.items():
        agents[agent_id].reset(view)
    # Whether an agent hands over its model calls, checked once. What isinstance(agent,
    # LogsCalls) asks of a runtime-checkable Protocol's method, without its slow machinery.
    logging = {a for a, agent in agents.items() if getattr(agent, "drain_calls", None) is not None}
    while batch := sim.pending:
        actions = await _decide([agents[d.agent_id].act(d.observation) for d in batch])
        for decision, action in zip(batch, actions, strict=True):
            agent_id = decision.agent_id
            if isinstance(action, InfrastructureError):
                sim.fail(agent_id, str(action))
                break
            if isinstance(action, BaseException):
                raise action
            calls = cast(LogsCalls, agents[agent_id]).drain_calls() if agent_id in logging else ()
            sim.answer(agent_id, action, calls)
    return sim.outcome()


def play_episode(
    scene: Scene,
    episode: Episode,
    agents: Mapping[str, Agent],
    config: SimConfig,
    *,
    geometry: Geometry | None = None,
    record_events: bool = True,
    probe: Probe | None = None,
) -> EpisodeOutcome:
    """:func:`run_episode` for callers without an event loop."""
    return asyncio.run(
        run_episode(
            scene, episode, agents, config,
            geometry=geometry, record_events=record_events, probe=probe,
        )
    )  # fmt: skip
