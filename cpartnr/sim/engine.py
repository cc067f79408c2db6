"""The episode engine: SimPy processes for the agents and an async driver that asks them to act.

Each agent is a SimPy process. When its action ends it looks around, builds its
observation (result text, then the messages of its inbox) and puts a decision request on
the driver's list. The driver runs the clock until some request is pending, collects every
request of that instant, and awaits ``agent.act(observation)`` in agent-id order (ties go
to agent_0, whose action also starts first), so an LLM agent's call is awaited while other
episodes run on. A call costs no sim time. The episode ends when both agents are Done or
at the step limit.

Choices where semantics.md leaves room (documented here, tested in ``tests/sim``):

- Preconditions are checked when an action starts; a skill's failed check costs one step,
  a call failure or parse error none. An in-place skill's effect happens at its start.
- ``Done[]`` takes no time; its :class:`ActionRecord` ends at the step a message wakes the
  agent (then its ``observation`` is the wake-up text), else at its start.
- A parse error's observation is the parser's text (no ``Unexpected failure!`` prefix);
  ``SendMessageTool`` answers with the feedback text; an empty message fails with
  ``Unexpected failure! - Message send failed: empty message field``.
- An agent without a policy (``agents`` lacks its id) is Done from step 0;
  a message can wake it and it then answers ``Done[]``. A capped agent (``SimConfig.capped``)
  is Done; a message can wake it, and it is capped again at its next call.
- Messages still in flight (``latency``) when both agents are Done are lost; a message
  that interrupts a Wait or Explore (``interrupt_on_message``) ends it with success, but
  never before the action's first step.
- Actions still running at the step limit are not listed in ``actions``.

``run_episode`` is the one entry point; ``play_episode`` is its synchronous twin.
"""

from __future__ import annotations

import asyncio
import random
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import simpy

from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Agent, AgentUsage, EpisodeView, LogsCalls, Observation
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.rules import FAILURE_PREFIX, MESSAGE_STEPS, SUCCESS
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.sim import channel
from cpartnr.sim.config import SimConfig
from cpartnr.sim.events import DoneReason, EventLog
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


def _fire(event: simpy.Event) -> None:
    if not event.triggered:
        event.succeed()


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


@dataclass
class _Slot:
    """One agent's life in the episode."""

    agent_id: str
    agent: Agent
    tools: frozenset[str]
    logs_calls: bool = False
    """Whether the agent hands over its model calls (checked once: a Protocol check is slow)."""
    done: bool = False
    wake: simpy.Event | None = None
    cycles: int = 0
    inbox: list[str] = field(default_factory=list)
    record: ActionRecord | None = None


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
        self.log: EventLog | None = EventLog() if record_events else None
        self.evaluator = Evaluator(episode, self.rt.state)
        self.rt.on_change = self._on_change
        self.rng = random.Random(f"{config.seed}:{episode.episode_id}")
        self.actions: list[ActionRecord] = []
        self.messages: list[MessageRecord] = []
        self.metrics = EpisodeMetrics()
        self.pending: list[tuple[_Slot, Observation, simpy.Event]] = []
        self.finished = False
        self.error: str | None = None
        self.slots: dict[str, _Slot] = {}
        for agent_id in sorted(episode.agents):
            played = agents.get(agent_id)
            tools = frozenset(tool_names(agent_id, config.condition))
            agent = played if played is not None else _IdleAgent()
            slot = _Slot(agent_id, agent, tools, logs_calls=isinstance(agent, LogsCalls))
            self.slots[agent_id] = slot
            if played is not None:
                played.reset(self._view(scene, geo, episode, agent_id))
            self.env.process(self._life(slot, start_done=played is None))

    def _view(self, scene: Scene, geo: Geometry, episode: Episode, agent_id: str) -> EpisodeView:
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

    # --- state changes ----------------------------------------------------------------

    def _on_change(self, actor: str, objects: tuple[str, ...]) -> None:
        step = self.rt.now
        newly = self.evaluator.update(self.rt.state, step, actor, objects)
        if self.log is not None:
            for index in newly:
                self.log.proposition_satisfied(step, index, actor)

    # --- one agent's life -------------------------------------------------------------

    def _life(self, slot: _Slot, start_done: bool) -> ProcGen:
        result, last, success, woken = "", None, None, False
        told: SkillResult | None = None  # the last result, for its failure and feedback kinds
        if start_done:
            # It stands in the house from step 0 (it looks there with look_at_start).
            look(self.rt, slot.agent_id)
            yield from self._done(slot, "done")
            result, woken = channel.WAKE_UP_TEXT, True
        while True:
            obs = self._observe(slot, result, last, success, woken, told)
            request = self.env.event()
            self.pending.append((slot, obs, request))
            action: Action = yield request
            if self.config.capped(slot.cycles):
                yield from self._done(slot, "max_cycles")
                result, success, woken, told = channel.WAKE_UP_TEXT, True, True, None
                continue
            record = self._start(slot, action)
            if self._is_done(slot, action):
                yield from self._done_action(slot, action, record)
                result, last, success, woken = channel.WAKE_UP_TEXT, action, True, True
                told = None
                continue
            outcome = yield from self._act(slot, action)
            record.end_step, record.result = self.rt.now, outcome.text
            record.success, record.ended = outcome.success, True
            if self.log is not None:
                self.log.action_ended(
                    record.end_step, slot.agent_id, record.action, outcome.text, outcome.success
                )
            result, last, success, woken = outcome.text, action, outcome.success, False
            told = outcome

    def _start(self, slot: _Slot, action: Action) -> ActionRecord:
        record = ActionRecord(slot.agent_id, action.text, self.rt.now)
        self.actions.append(record)
        slot.record = record
        if self.log is not None:
            steps = planned_steps(self.rt, slot.agent_id, action, slot.tools)
            self.log.action_started(record.start_step, slot.agent_id, record.action, steps)
        return record

    def _is_done(self, slot: _Slot, action: Action) -> bool:
        if action.error is not None or action.tool != DONE_TOOL:
            return False
        return check_call(self.rt, slot.agent_id, action, slot.tools) is None

    def _done_action(self, slot: _Slot, action: Action, record: ActionRecord) -> ProcGen:
        """``Done[]`` takes no time; its record ends when a message wakes the agent."""
        record.result, record.success, record.ended = SUCCESS, True, True
        record.end_step = record.start_step
        if self.log is not None:
            self.log.action_ended(record.start_step, slot.agent_id, record.action, SUCCESS, True)
        # A script that runs out answers Done with an empty raw text.
        yield from self._done(slot, "script_end" if action.raw == "" else "done")
        record.end_step = self.rt.now

    def _observe(
        self,
        slot: _Slot,
        result: str,
        last: Action | None,
        success: bool | None,
        woken: bool,
        told: SkillResult | None,
    ) -> Observation:
        agent_id = slot.agent_id
        look(self.rt, agent_id)
        messages = tuple(slot.inbox)
        slot.inbox.clear()
        text = "\n".join((result, *messages)) if result else "\n".join(messages)
        if slot.record is not None:
            slot.record.observation = text
        if self.log is not None:
            self.log.observation(self.rt.now, agent_id, text)
        self.rt.notify("decision", agent_id)
        return Observation(
            agent_id, self.rt.now, result, messages, text, self.rt.graphs[agent_id],
            last, success, woken, self.rt.room(agent_id),
            told.kind if told else None, told.feedback if told else None,
        )  # fmt: skip

    def _act(self, slot: _Slot, action: Action) -> Generator[simpy.Event, Any, SkillResult]:
        action = as_called(self.config, action)
        if action.error is not None:
            # No step: the original answers a parse error before any env step.
            return SkillResult(action.error, False, "syntax_error")
        if action.tool == MESSAGE_TOOL and MESSAGE_TOOL in slot.tools:
            outcome = self._send(slot, action.args[0] if action.args else "")
            yield self.env.timeout(MESSAGE_STEPS)
            return outcome
        return (yield from run_action(self.rt, slot.agent_id, action, slot.tools))

    def _done(self, slot: _Slot, reason: DoneReason) -> ProcGen:
        """Stay Done until a message wakes the agent (never, once it has used its cycles)."""
        slot.done = True
        if self.log is not None:
            self.log.agent_done(self.rt.now, slot.agent_id, reason)
        if all(s.done for s in self.slots.values()):
            self.finished = True
        slot.wake = self.env.event()
        yield slot.wake
        slot.wake = None
        slot.done = False
        self.metrics.wake_ups += 1
        if self.log is not None:
            self.log.agent_woken(self.rt.now, slot.agent_id)

    # --- the channel ------------------------------------------------------------------

    def _send(self, slot: _Slot, text: str) -> SkillResult:
        rt, cfg, sender = self.rt, self.config, slot.agent_id
        delivered_to: list[str] = []
        feedback, success, body = "", False, text.strip()
        reason: channel.Reason = "empty"
        told: MessageFeedback | None = None
        for other in self.slots.values():
            if other is slot:
                continue
            delivery = channel.decide(
                text,
                recipient=other.agent_id,
                sender_room=rt.room(sender),
                recipient_room=rt.room(other.agent_id),
                distance_m=self._distance(sender, other.agent_id),
                range_m=cfg.range,
                recipient_done=other.done,
                wake_up=cfg.wake_up,
                loss_draw=self.rng.random() if cfg.loss_probability > 0 else None,
                loss_probability=cfg.loss_probability,
                max_chars=cfg.max_chars,
            )
            mode = cfg.condition
            feedback = channel.feedback_text(
                mode, delivery, range_m=cfg.range, preset=cfg.feedback_preset
            )
            told = channel.feedback_kind(mode, delivery, preset=cfg.feedback_preset)
            reason, body, success = delivery.reason, delivery.text, delivery.delivered
            if delivery.delivered:
                delivered_to.append(other.agent_id)
                self._deliver_later(other, sender, delivery.text)
            elif self.log is not None and reason != "empty":
                self.log.message_lost(rt.now, sender, other.agent_id, delivery.reason)
        if reason == "empty":
            feedback = FAILURE_PREFIX + feedback
        self._count_message(sender, body, delivered_to, feedback, reason)
        return SkillResult(feedback, success, "message_empty" if reason == "empty" else None, told)

    def _distance(self, a: str, b: str) -> float:
        rt = self.rt
        pa, pb = rt.position(a), rt.position(b)
        if self.config.range_metric == "geodesic":
            return rt.geo.path_length(pa, pb, rt.room(a), rt.room(b))
        return channel.rounded_distance(pa, pb)

    def _count_message(
        self,
        sender: str,
        text: str,
        delivered_to: list[str],
        feedback: str,
        reason: channel.Reason,
    ) -> None:
        m = self.metrics
        m.messages_attempted += 1
        m.dialogue_length += 1
        if delivered_to:
            m.messages_delivered += 1
        else:
            m.messages_failed += 1
            m.failed_by_reason[reason] = m.failed_by_reason.get(reason, 0) + 1
        step = self.rt.now
        self.messages.append(MessageRecord(sender, step, text, delivered_to, feedback, reason))
        if self.log is not None:
            self.log.message_sent(step, sender, text, feedback, delivered_to, reason)

    def _deliver_later(self, slot: _Slot, sender: str, text: str) -> None:
        if self.config.latency == 0:
            self._deliver(slot, sender, text)
            return
        timer = self.env.timeout(self.config.latency)
        timer.callbacks.append(lambda _event: self._deliver(slot, sender, text))

    def _deliver(self, slot: _Slot, sender: str, text: str) -> None:
        if self.finished:
            return
        slot.inbox.append(channel.message_line(sender, text))
        if self.log is not None:
            self.log.message_delivered(self.rt.now, slot.agent_id, sender, text)
        if slot.wake is not None and not slot.wake.triggered and self.config.wake_up:
            # Awake from this instant: a partner going Done now must not end the episode.
            slot.done = False
            slot.wake.succeed()
        interrupt = self.rt.interrupts.get(slot.agent_id)
        if interrupt is not None and not interrupt.triggered:
            started = slot.record.start_step if slot.record is not None else 0
            if self.rt.now > started:
                interrupt.succeed()
            else:
                # An action takes at least one step, even when a message cuts it short.
                self.env.timeout(1).callbacks.append(lambda _e: _fire(interrupt))

    # --- the driver -------------------------------------------------------------------

    async def drive(self) -> None:
        """Run the clock and answer decisions until both agents are Done or time is up."""
        env, limit = self.env, self.config.step_limit
        while not self.finished:
            while not self.pending:
                if self.finished or env.peek() >= limit:
                    return
                env.step()
            # Let every process due at this instant reach its decision (ties by agent id).
            while env.peek() == env.now:
                env.step()
            batch = sorted(self.pending, key=lambda item: item[0].agent_id)
            self.pending.clear()
            for slot, obs, request in batch:
                slot.cycles += 1
                try:
                    action = await slot.agent.act(obs)
                except InfrastructureError as exc:
                    self.error = f"{slot.agent_id}: {exc}"
                    return
                self._log_calls(slot)
                request.succeed(action)

    def _log_calls(self, slot: _Slot) -> None:
        """Move an LLM agent's calls of this decision into the event log."""
        if not slot.logs_calls:
            return
        calls = cast(LogsCalls, slot.agent).drain_calls()  # drained even when not logging
        if self.log is None:
            return
        for call in calls:
            self.log.llm_call(
                self.rt.now, slot.agent_id, call.prompt, call.output,
                call.prompt_tokens, call.completion_tokens, call.latency_s,
            )  # fmt: skip

    def outcome(self) -> EpisodeOutcome:
        """Close the episode and gather its metrics."""
        m = self.metrics
        ended = self.finished or self.error is not None
        m.sim_steps = self.rt.now if ended else self.config.step_limit
        m.truncated = not ended
        m.planning_cycles = {a: s.cycles for a, s in self.slots.items()}
        result = self.evaluator.result()
        m.success = result.success and self.error is None
        m.percent_complete = result.percent_complete
        m.robot_share = result.robot_share
        log = self.log if self.log is not None else EventLog()
        if self.log is not None:
            self.log.episode_ended(
                m.sim_steps, m.success, m.percent_complete, m.sim_steps, m.truncated
            )
        return EpisodeOutcome(
            episode_id=self.rt.episode.episode_id,
            condition=self.config.condition,
            actions=[a for a in self.actions if a.ended],
            messages=self.messages,
            metrics=m,
            events=log,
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
        record_events: keep the typed event log (off in fast sweeps).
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
