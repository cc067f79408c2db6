"""The episode engine: one SimPy process per agent, and an async driver that asks them to act.

Each agent is a SimPy process (:meth:`_Run.life`). When its action ends it looks around,
builds its observation (result text, then the messages of its inbox) and puts a decision
request on the driver's list. The driver (:meth:`_Run.drive`) runs the clock until some
request is pending, collects every request of that instant, and awaits
``agent.act(observation)`` in agent-id order (ties go to agent_0, whose action also starts
first), so an LLM agent's call is awaited while other episodes run on. A call costs no sim
time. The episode ends when both agents are Done or at the step limit. The channel's
machinery (latency, inboxes, wake-ups, cuts, message records) is
:class:`~cpartnr.sim.delivery.Courier`'s.

Choices where docs/semantics.md leaves room (documented here, tested in ``tests/sim``):

- Preconditions are checked when an action starts; a skill's failed check costs one step,
  a call failure or parse error none. An in-place skill's effect happens at its start.
- ``Done[]`` takes no time; its :class:`ActionRecord` ends at the step a message wakes the
  agent (then its ``observation`` is the wake-up text), else at its start.
- A parse error's observation is the parser's text (no ``Unexpected failure!`` prefix);
  ``SendMessageTool`` takes no sim step and answers with the feedback text, an empty
  message with the preset's failure text (the original's has no prefix).
- An agent without a policy (``agents`` lacks its id) is Done from step 0;
  a message can wake it and it then answers ``Done[]``. A capped agent (``SimConfig.capped``)
  is Done; a message can wake it, and it is capped again at its next call.
- Messages still in flight (``latency``) when both agents are Done are lost; a message
  that interrupts a Wait or Explore (``interrupt_on_message``) ends it with success, but
  never before the action's first step. An action runs in its agent's process, and the
  cut is that process's ``Process.interrupt``.
- Actions still running at the step limit are not listed in ``actions``.

``run_episode`` is the one entry point; ``play_episode`` is its synchronous twin.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Coroutine, Generator, Mapping
from dataclasses import dataclass
from typing import Any, cast

import simpy

from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Agent, AgentUsage, EpisodeView, LogsCalls, Observation
from cpartnr.rules import MESSAGE_STEPS, SUCCESS
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.sim.channel import WAKE_UP_TEXT
from cpartnr.sim.config import SimConfig
from cpartnr.sim.delivery import Courier, Party
from cpartnr.sim.events import DoneReason, EventLog, NullEventLog
from cpartnr.sim.outcome import ActionRecord, EpisodeMetrics, EpisodeOutcome, MessageRecord
from cpartnr.sim.perception import look, reveal_all
from cpartnr.sim.runtime import Runtime, scene_geometry
from cpartnr.sim.skills import as_called, check_call, planned_steps, run_action
from cpartnr.sim.skills_base import SkillResult
from cpartnr.sim.tools import DONE_TOOL, MESSAGE_TOOL, tool_names, tool_specs
from cpartnr.tasks.evaluation import Evaluator
from cpartnr.tasks.models import Episode

__all__ = [
    "ActionRecord",
    "EpisodeMetrics",
    "EpisodeOutcome",
    "MessageRecord",
    "play_episode",
    "run_episode",
]

Probe = Callable[[str, Runtime, str], None]
ProcGen = Generator[simpy.Event, Any, None]


class _IdleAgent:
    """The policy of an agent nobody plays: Done from the start, Done again if woken."""

    kind = "idle"

    def reset(self, view: EpisodeView) -> None:
        """Nothing to remember."""

    async def act(self, observation: Observation) -> Action:
        """Always ``Done[]``."""
        return Action.call(DONE_TOOL)

    def usage(self) -> AgentUsage:
        """No LLM."""
        return AgentUsage()


@dataclass(kw_only=True, eq=False)
class _Slot(Party):
    """One agent's life in the episode: its policy, its tools, its planning cycles."""

    agent: Agent
    tools: frozenset[str]
    logs_calls: bool = False
    """Whether the agent hands over its model calls (checked once: a Protocol check is slow)."""
    cycles: int = 0


@dataclass(slots=True)
class _After:
    """What an agent observes next: how its last action ended, and whether a message woke it."""

    result: str = ""
    last: Action | None = None
    success: bool | None = None
    woken: bool = False
    told: SkillResult | None = None
    """The last action's result, for its failure and feedback kinds."""


async def _decide(acts: list[Coroutine[Any, Any, Action]]) -> list[Action | BaseException]:
    """The agents' decisions of one instant, in the order asked; a failure is its exception.

    One decision is awaited directly (a task per lone decision costs scripted sweeps time).
    """
    if len(acts) == 1:
        try:
            return [await acts[0]]
        except Exception as exc:  # handed back like gather's, so one path handles both
            return [exc]
    return list(await asyncio.gather(*acts, return_exceptions=True))


class _Run:
    """The state of one episode while it runs."""

    def __init__(
        self,
        scene: Scene,
        episode: Episode,
        agents: Mapping[str, Agent],
        config: SimConfig,
        geometry: Geometry | None,
        record_events: bool,
        probe: Probe | None,
    ) -> None:
        self.env = simpy.Environment()
        self.config = config
        geo = scene_geometry(scene, geometry)
        self.rt = Runtime.create(self.env, scene, geo, episode, config)
        self.rt.probe = probe
        if config.full_observability:
            reveal_all(self.rt)
        self.log: EventLog = EventLog() if record_events else NullEventLog()
        self.evaluator = Evaluator(episode, self.rt.state, rules=config.evaluation_rules)
        self.rt.on_change = self._on_change
        self.actions: list[ActionRecord] = []
        self.metrics = EpisodeMetrics()
        self.pending: list[tuple[_Slot, Observation, simpy.Event]] = []
        self.finished = False
        self.error: str | None = None
        self.rounds = 0
        """Decision rounds so far (the original's loop iterations, bounded like its steps)."""
        self.slots: dict[str, _Slot] = {}
        self.courier = Courier(self.rt, self.slots, self.log, self.metrics)
        for agent_id in sorted(episode.agents):
            played = agents.get(agent_id)
            agent = played if played is not None else _IdleAgent()
            tools = frozenset(tool_names(agent_id, config.condition))
            slot = _Slot(
                agent_id=agent_id, agent=agent, tools=tools, logs_calls=isinstance(agent, LogsCalls)
            )
            self.slots[agent_id] = slot
            if played is not None:
                played.reset(self._view(scene, geo, episode, agent_id))
            slot.process = self.env.process(self.life(slot, start_done=played is None))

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

    # --- one agent's life -------------------------------------------------------------

    def life(self, slot: _Slot, start_done: bool) -> ProcGen:
        """The agent's process: observe, ask for a decision, act; until Done for good."""
        after = _After()
        if start_done:
            # It stands in the house from step 0 (it looks there with look_at_start).
            look(self.rt, slot.agent_id)
            yield from self._done(slot, "done")
            after = _After(WAKE_UP_TEXT, woken=True)
        while True:
            obs = self._observe(slot, after)
            request = self.env.event()
            self.pending.append((slot, obs, request))
            action: Action = yield request
            if self.config.capped(slot.cycles):
                yield from self._done(slot, "max_cycles")
                after = _After(WAKE_UP_TEXT, last=after.last, success=True, woken=True)
                continue
            record = self._start(slot, action)
            if self._is_done(slot, action):
                yield from self._done_action(slot, action, record)
                after = _After(WAKE_UP_TEXT, last=action, success=True, woken=True)
                continue
            outcome = yield from self._act(slot, action)
            self._end(slot, record, outcome)
            after = _After(outcome.text, last=action, success=outcome.success, told=outcome)

    def _observe(self, slot: _Slot, after: _After) -> Observation:
        """Look, empty the inbox, and build the observation the agent decides on."""
        agent_id, rt = slot.agent_id, self.rt
        look(rt, agent_id)
        messages = tuple(slot.inbox)
        slot.inbox.clear()
        result = after.result
        text = "\n".join((result, *messages)) if result else "\n".join(messages)
        if slot.record is not None:
            slot.record.observation = text
        self.log.observation(step=rt.now, agent=agent_id, text=text)
        rt.notify("decision", agent_id)
        return Observation(
            agent_id, rt.now, result, messages, text, rt.graphs[agent_id],
            after.last, after.success, after.woken, rt.room(agent_id),
            told.kind if (told := after.told) else None, told.feedback if told else None,
        )  # fmt: skip

    def _start(self, slot: _Slot, action: Action) -> ActionRecord:
        """Open the action's record (and log its planned duration)."""
        record = ActionRecord(slot.agent_id, action.text, self.rt.now)
        self.actions.append(record)
        slot.record = record
        slot.actions_started += 1
        if self.log.recording:  # the planned duration costs a path search; only the log wants it
            steps = planned_steps(self.rt, slot.agent_id, action, slot.tools)
            self.log.action_started(
                step=record.start_step, agent=slot.agent_id, action=record.action, duration=steps
            )
        return record

    def _end(self, slot: _Slot, record: ActionRecord, outcome: SkillResult) -> None:
        """Close the action's record with its outcome."""
        record.end_step, record.result = self.rt.now, outcome.text
        record.success, record.ended = outcome.success, True
        self.log.action_ended(
            step=record.end_step,
            agent=slot.agent_id,
            action=record.action,
            result=outcome.text,
            success=outcome.success,
        )

    def _is_done(self, slot: _Slot, action: Action) -> bool:
        """Whether the action is a valid ``Done[]``."""
        if action.error is not None or action.tool != DONE_TOOL:
            return False
        return check_call(self.rt, slot.agent_id, action, slot.tools) is None

    def _done_action(self, slot: _Slot, action: Action, record: ActionRecord) -> ProcGen:
        """``Done[]`` takes no time; its record ends when a message wakes the agent."""
        self._end(slot, record, SkillResult(SUCCESS, True))
        # A script that runs out answers Done with an empty raw text.
        yield from self._done(slot, "script_end" if action.raw == "" else "done")
        record.end_step = self.rt.now

    def _act(self, slot: _Slot, action: Action) -> Generator[simpy.Event, Any, SkillResult]:
        """Run the action for its duration in the agent's process; its outcome."""
        action = as_called(self.config, action)
        if action.error is not None:
            # No step: the original answers a parse error before any env step.
            return SkillResult(action.error, False, "syntax_error")
        if action.tool == MESSAGE_TOOL and MESSAGE_TOOL in slot.tools:
            outcome = self.courier.send(slot, action.args[0] if action.args else "")
            yield self.env.timeout(MESSAGE_STEPS)
            return outcome
        return (yield from run_action(self.rt, slot.agent_id, action, slot.tools))

    def _done(self, slot: _Slot, reason: DoneReason) -> ProcGen:
        """Stay Done until a message wakes the agent."""
        slot.done = True
        self.log.agent_done(step=self.rt.now, agent=slot.agent_id, reason=reason)
        if all(s.done for s in self.slots.values()):
            self.finished = True
        slot.wake = self.env.event()
        yield slot.wake
        slot.wake = None
        slot.done = False
        self.metrics.wake_ups += 1
        self.log.agent_woken(step=self.rt.now, agent=slot.agent_id)

    # --- the driver -------------------------------------------------------------------

    async def drive(self) -> None:
        """Run the clock and answer decisions until both agents are Done or time is up.

        Actions that take no step (sends, call failures) let agents decide again at the
        same instant; the original bounds its loop iterations by the step limit too (O
        evaluation/evaluation_runner.py:569, 626), so ``step_limit`` rounds of decisions
        end an episode as truncated even if the clock has not reached it.
        """
        env, limit = self.env, self.config.step_limit
        while not self.finished:
            self.rounds += 1
            if self.rounds > limit:
                return
            while not self.pending:
                if self.finished or env.peek() >= limit:
                    return
                env.step()
            # Let every process due at this instant reach its decision (ties by agent id).
            while env.peek() == env.now:
                env.step()
            batch = sorted(self.pending, key=lambda item: item[0].agent_id)
            self.pending.clear()
            # The observations of this instant are fixed: both agents decide at once (an
            # LLM agent's calls are in flight together), and their actions are handed back
            # in agent-id order, so the log is the same as one after the other.
            actions = await _decide([slot.agent.act(obs) for slot, obs, _ in batch])
            for (slot, _, request), action in zip(batch, actions, strict=True):
                slot.cycles += 1
                if isinstance(action, InfrastructureError):
                    self.error = f"{slot.agent_id}: {action}"
                    return
                if isinstance(action, BaseException):
                    raise action
                self._log_calls(slot)
                request.succeed(action)

    def _log_calls(self, slot: _Slot) -> None:
        """Move an LLM agent's calls of this decision into the event log."""
        if not slot.logs_calls:
            return
        calls = cast(LogsCalls, slot.agent).drain_calls()  # drained even when not logging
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

    def outcome(self) -> EpisodeOutcome:
        """Close the episode and gather its metrics."""
        m = self.metrics
        ended = self.finished or self.error is not None
        by_clock = not ended and self.rounds <= self.config.step_limit
        m.sim_steps = self.config.step_limit if by_clock else self.rt.now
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

    Args:
        scene: the house.
        episode: the task (its ``scene_id`` should be ``scene``'s).
        agents: the agents by id (``agent_0`` robot, ``agent_1`` human); an id without an
            agent is Done from the start (a message may wake it; it then answers Done).
        config: the episode's options.
        geometry: the scene's geometry; pass one :class:`~cpartnr.sim.runtime.SceneGeometry`
            per scene to share its path cache across episodes.
        record_events: keep the typed event log (off in fast sweeps: the outcome's
            ``events`` is then an empty :class:`~cpartnr.sim.events.NullEventLog`).
        probe: a test hook called as ``probe(kind, runtime, agent)`` on every state change,
            look and decision.

    Returns:
        The outcome; ``outcome.error`` is set if an agent's ``act`` raised an
        :class:`~cpartnr.errors.InfrastructureError` (any other exception propagates).
    """
    run = _Run(scene, episode, agents, config, geometry, record_events, probe)
    await run.drive()
    return run.outcome()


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
