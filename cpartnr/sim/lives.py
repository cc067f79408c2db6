"""The agents' lives in an episode: one SimPy process each, from decision to decision.

An agent's process (:meth:`Lives.life`) looks, builds its observation (result text, then
the messages of its inbox), puts a decision request on :attr:`Lives.requests` and waits
for its action; then it runs the action for its duration (the skill executors of
:mod:`cpartnr.sim.skills`, the courier for a send) and starts again. ``Done[]`` parks it
until a message wakes it. :class:`~cpartnr.sim.engine.Simulation` adds the clock's
driver and the answers (docs/architecture.md, "The stepping engine").
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import cast

import simpy

from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import CallRecord, Observation
from cpartnr.rules import MESSAGE_STEPS, SUCCESS
from cpartnr.sim.channel import WAKE_UP_TEXT
from cpartnr.sim.config import SimConfig
from cpartnr.sim.delivery import Courier, Party
from cpartnr.sim.events import DoneReason, EventLog
from cpartnr.sim.outcome import ActionRecord, EpisodeMetrics
from cpartnr.sim.perception import look
from cpartnr.sim.runtime import Runtime
from cpartnr.sim.skills import as_called, check_call, planned_steps, run_action
from cpartnr.sim.skills_base import SkillResult
from cpartnr.sim.tools import DONE_TOOL, MESSAGE_TOOL

ProcGen = Generator[simpy.Event, object, None]
"""An agent's process: it yields SimPy events and is sent their values."""


@dataclass(kw_only=True, eq=False)
class Slot(Party):
    """One agent's life in the episode: its tools, whether someone plays it, its cycles."""

    tools: frozenset[str]
    played: bool = True
    """False for an agent nobody plays: the engine answers ``Done[]`` for it."""
    waiting: bool = False
    """Whether its decision of this instant awaits the caller's answer."""
    answer: Action | None = None
    """Its answer of this instant, until it is handed back."""
    calls: Sequence[CallRecord] = ()
    """The model calls that answer cost (for the log)."""
    cycles: int = 0


@dataclass(slots=True)
class After:
    """What an agent observes next: how its last action ended, and whether a message woke it."""

    result: str = ""
    last: Action | None = None
    success: bool | None = None
    woken: bool = False
    told: SkillResult | None = None
    """The last action's result, for its failure and feedback kinds."""


Request = tuple[Slot, Observation, simpy.Event]
"""A decision an agent's process waits for: the agent, its observation, the answer event."""


class Lives:
    """The processes of an episode's agents (the engine's SimPy side).

    Its subclass sets every attribute below before a process starts.
    """

    env: simpy.Environment
    config: SimConfig
    rt: Runtime
    log: EventLog
    courier: Courier
    slots: dict[str, Slot]
    metrics: EpisodeMetrics
    actions: list[ActionRecord]
    requests: list[Request]
    finished: bool

    def life(self, slot: Slot, start_done: bool) -> ProcGen:
        """The agent's process: observe, ask for a decision, act; until Done for good."""
        after = After()
        if start_done:
            # It stands in the house from step 0 (it looks there with look_at_start).
            look(self.rt, slot.agent_id)
            yield from self._done(slot, "done")
            after = After(WAKE_UP_TEXT, woken=True)
        while True:
            obs = self._observe(slot, after)
            request = self.env.event()
            self.requests.append((slot, obs, request))
            action = cast(Action, (yield request))  # the answer event's value
            if self.config.capped(slot.cycles):
                yield from self._done(slot, "max_cycles")
                after = After(WAKE_UP_TEXT, last=after.last, success=True, woken=True)
                continue
            record = self._start(slot, action)
            if self._is_done(slot, action):
                yield from self._done_action(slot, action, record)
                after = After(WAKE_UP_TEXT, last=action, success=True, woken=True)
                continue
            outcome = yield from self._act(slot, action)
            self._end(slot, record, outcome)
            after = After(outcome.text, last=action, success=outcome.success, told=outcome)

    def _observe(self, slot: Slot, after: After) -> Observation:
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

    def _start(self, slot: Slot, action: Action) -> ActionRecord:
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

    def _end(self, slot: Slot, record: ActionRecord, outcome: SkillResult) -> None:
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

    def _is_done(self, slot: Slot, action: Action) -> bool:
        """Whether the action is a valid ``Done[]``."""
        if action.error is not None or action.tool != DONE_TOOL:
            return False
        return check_call(self.rt, slot.agent_id, action, slot.tools) is None

    def _done_action(self, slot: Slot, action: Action, record: ActionRecord) -> ProcGen:
        """``Done[]`` takes no time; its record ends when a message wakes the agent."""
        self._end(slot, record, SkillResult(SUCCESS, True))
        # A script that runs out answers Done with an empty raw text.
        yield from self._done(slot, "script_end" if action.raw == "" else "done")
        record.end_step = self.rt.now

    def _act(self, slot: Slot, action: Action) -> Generator[simpy.Event, object, SkillResult]:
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

    def _done(self, slot: Slot, reason: DoneReason) -> ProcGen:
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
