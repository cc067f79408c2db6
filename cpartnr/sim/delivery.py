"""The channel at work in a running episode: sends, latency, inboxes, wake-ups and cuts.

:mod:`cpartnr.sim.channel` holds the rules (who is in range, which feedback text) as pure
functions; :class:`Courier` applies them at the send instant and carries out the result
(docs/semantics.md, "The message channel"): it measures the two agents, draws the loss
number from the episode's seeded RNG, tells the sender, counts the message in the
episode's metrics and records it, then puts the message in the recipient's inbox
``latency`` steps later, waking the recipient if it is Done. With ``interrupt_on_message``
a delivered message also cuts the recipient's Wait or Explore short, never before the
action's first step: the courier interrupts the recipient's SimPy process
(``Process.interrupt``) while it waits on an interruptible hold.

The rooms the rule compares are the robot's estimate (:func:`robot_estimated_room`, as
the original looks both agents up in the robot's world graph: HoBeom/Communicative-PARTNR
``habitat_llm/tools/perception/send_message_tool.py:84-113``), or the true rooms with
``channel_true_rooms``. A send costs no sim step (``SEND_MESSAGE.steps`` is 0: the
original's SendMessageTool is a perception tool without a low-level action,
``habitat_llm/agent/agent.py:204-206``). With the quirk ``first_message_drop`` a send by an
agent's first action finds no recipient (the original's recipient loop runs over the
empty action history of the first loop iteration, ``send_message_tool.py:184-188`` and
``habitat_llm/evaluation/evaluation_runner.py:677-680``).

Messages still in flight when every agent is Done are lost.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field

import simpy

from cpartnr.protocol.agent import ROBOT
from cpartnr.protocol.channel import Endpoint, FeedbackModel, Send
from cpartnr.protocol.conditions import feedback_mode
from cpartnr.protocol.tools import FailureKind
from cpartnr.scene.geometry import Point
from cpartnr.sim import channel, plugins
from cpartnr.sim.config import SimConfig
from cpartnr.sim.events import EventLog
from cpartnr.sim.outcome import ActionRecord, EpisodeMetrics, MessageRecord
from cpartnr.sim.runtime import Runtime
from cpartnr.sim.skills_base import CuttableHold, SkillResult


@dataclass(kw_only=True, eq=False)
class Party:
    """One agent as the channel sees it (the engine's agent slot extends it).

    Attributes:
        agent_id: the agent.
        inbox: delivered message lines not yet observed.
        done: the agent is in the Done state.
        wake: the event a delivered message triggers to wake the Done agent.
        process: the agent's SimPy process (its actions run in it).
        record: the agent's current (or last) action.
        actions_started: how many actions the agent has started (its first is its decision
            on the first loop iteration, for ``first_message_drop``).
    """

    agent_id: str
    inbox: list[str] = field(default_factory=list)
    done: bool = False
    wake: simpy.Event | None = None
    process: simpy.Process | None = None
    record: ActionRecord | None = None
    actions_started: int = 0


class Courier:
    """Sends and delivers the messages of one episode, and keeps their records.

    Args:
        rt: the episode's runtime (clock, positions, rooms, geometry).
        parties: every agent by id, in id order.
        log: the episode's event log.
        metrics: the episode's metrics; the courier counts the messages in them.
    """

    def __init__(
        self,
        rt: Runtime,
        parties: Mapping[str, Party],
        log: EventLog,
        metrics: EpisodeMetrics,
    ) -> None:
        self.rt = rt
        self.config: SimConfig = rt.config
        self.parties = parties
        self.log = log
        self.metrics = metrics
        self.messages: list[MessageRecord] = []
        self.rng = random.Random(f"{self.config.seed}:{rt.episode.episode_id}")
        cfg = self.options = self.config.channel
        self.model = plugins.make_channel(cfg.model, cfg.model_options)
        self.settings = cfg.settings
        mode = feedback_mode(self.config.condition)
        self.feedback: FeedbackModel | None = None
        if mode is not None:
            self.feedback = plugins.make_feedback(cfg.feedback_mode or mode, cfg.feedback_preset)

    def send(self, sender: Party, text: str) -> SkillResult:
        """Apply the channel's rules to one ``SendMessageTool[text]`` now; the sender's outcome.

        Every other agent gets its own verdict of the channel model; the feedback mode
        tells the last recipient's (there is one with two agents). An empty text fails with
        the preset's text (the original's has no ``Unexpected failure!`` prefix:
        send_message_tool.py:175-181).
        """
        sender_id = sender.agent_id
        delivered_to: list[str] = []
        others = [p for p in self.parties.values() if p is not sender]
        if self.config.quirk("first_message_drop") and sender.actions_started == 1:
            limit = self.options.max_chars
            fates = [channel.dropped(text, recipient=p.agent_id, max_chars=limit) for p in others]
        else:
            fates = [self._decide(sender, other, text) for other in others]
        feedback, told = "", None
        tell = self.feedback
        assert tell is not None, "SendMessageTool in a condition without a channel"
        for other, delivery in zip(others, fates, strict=True):
            feedback, told = tell.observe(delivery, range_m=self._range())
            if delivery.delivered:
                delivered_to.append(other.agent_id)
                self._deliver_later(other, sender_id, delivery.text, delivery.delay)
            elif delivery.reason != "empty":
                self.log.message_lost(
                    step=self.rt.now, sender=sender_id, recipient=other.agent_id,
                    reason=delivery.reason,
                )  # fmt: skip
        last = fates[-1] if fates else None
        reason: channel.Reason = last.reason if last else "empty"
        body = last.text if last else text.strip()
        self._count(sender_id, body, delivered_to, feedback, reason)
        kind: FailureKind | None = "message_empty" if reason == "empty" else None
        return SkillResult(feedback, bool(last and last.delivered), kind, told)

    def _range(self) -> float:
        """The range the rule applies (0 is any distance; ``same_room_only`` makes it 0)."""
        return channel.effective_range(self.options.range, self.options.same_room_only)

    def _decide(self, sender: Party, other: Party, text: str) -> channel.Delivery:
        """The channel model's verdict for one recipient, measured now."""
        rt, a, b = self.rt, sender.agent_id, other.agent_id
        pa, pb = rt.position(a), rt.position(b)
        send = Send(
            Endpoint(a, self.channel_room(a, pa), pa, sender.done),
            Endpoint(b, self.channel_room(b, pb), pb, other.done),
            text, self._distance(a, b, pa, pb), rt.now, self.rng, self.settings, rt.geo,
        )  # fmt: skip
        return self.model.deliver(send)

    def channel_room(self, agent_id: str, point: Point | None = None) -> str:
        """The agent's room as the channel sees it: the robot's estimate, or the true room.

        ``point`` is the agent's position now, where the caller has it already.
        """
        if self.options.channel_true_rooms:
            return self.rt.room(agent_id)
        return robot_estimated_room(self.rt, agent_id, point)

    def _distance(self, a: str, b: str, pa: Point, pb: Point) -> float:
        """The distance of agents ``a`` at ``pa`` and ``b`` at ``pb`` by the range metric."""
        rt = self.rt
        if self.options.range_metric == "geodesic":
            return rt.geo.path_length(pa, pb, rt.room(a), rt.room(b))
        return channel.rounded_distance(pa, pb)

    def _count(
        self,
        sender: str,
        text: str,
        delivered_to: list[str],
        feedback: str,
        reason: channel.Reason,
    ) -> None:
        """Count one send in the metrics, keep its record and log it."""
        m = self.metrics.messages
        m.attempted += 1
        self.metrics.dialogue_length += 1
        if delivered_to:
            m.delivered += 1
        else:
            m.failed += 1
            m.failed_by_reason[reason] = m.failed_by_reason.get(reason, 0) + 1
        step = self.rt.now
        self.messages.append(MessageRecord(sender, step, text, delivered_to, feedback, reason))
        self.log.message_sent(
            step=step,
            sender=sender,
            text=text,
            feedback=feedback,
            delivered_to=delivered_to,
            reason=reason,
        )

    def _deliver_later(self, party: Party, sender: str, text: str, delay: int) -> None:
        """Deliver now, or ``delay`` steps from now (the model's, ``latency`` by default)."""
        if delay == 0:
            self._deliver(party, sender, text)
            return
        timer = self.rt.env.timeout(delay)
        timer.callbacks.append(lambda _event: self._deliver(party, sender, text))

    def _deliver(self, party: Party, sender: str, text: str) -> None:
        """Put the message in the inbox, wake a Done recipient, cut an interruptible action."""
        if all(p.done for p in self.parties.values()):
            return  # the episode is over: the message is lost
        party.inbox.append(channel.message_line(sender, text, self.options.feedback_preset))
        self.log.message_delivered(
            step=self.rt.now, recipient=party.agent_id, sender=sender, text=text
        )
        if party.wake is not None and not party.wake.triggered and self.options.wake_up:
            # Awake from this instant: a partner going Done now must not end the episode.
            party.done = False
            party.wake.succeed()
        if party.record is not None:
            self._cut(party, party.record)

    def _cut(self, party: Party, record: ActionRecord) -> None:
        """Interrupt the action ``record`` if it is still running and waits on a cuttable hold.

        An action takes at least one step, even when a message cuts it short; a hold whose
        time is up at this instant completes, and the cut falls on the action's next hold.
        """
        process, env = party.process, self.rt.env
        if party.record is not record or process is None or not process.is_alive:
            return
        hold = process.target
        if not isinstance(hold, CuttableHold):
            return
        if env.now <= record.start_step or hold.ends_at <= env.now:
            delay = 1 if env.now <= record.start_step else 0
            env.timeout(delay).callbacks.append(lambda _event: self._cut(party, record))
            return

        def interrupt(_event: simpy.Event) -> None:
            if process.target is hold:
                process.interrupt("message")

        # The cut lands two events after the delivery, as the interrupt event and the
        # condition of earlier versions took: the same-instant order stays as it was.
        env.timeout(0).callbacks.append(lambda _event: env.timeout(0).callbacks.append(interrupt))


def robot_estimated_room(rt: Runtime, agent_id: str, point: Point | None = None) -> str:
    """The agent's room as the robot's world graph estimates it, now (at ``point`` if given).

    The original looks both agents up in the robot's graph (send_message_tool.py:84-113)
    and lets the entities nearest the agent vote (:func:`~cpartnr.sim.channel.estimated_room`).
    The entities are the graph's furniture at their points (floors have no position in the
    original: perception/perception_sim.py:280-291) and the objects it believes placed or
    held, at their believed furniture or their holder; an object believed lost (``location
    unknown``) has no position here, where the original keeps its last one.
    """
    graph = rt.graphs.get(ROBOT)
    if graph is None:
        return channel.UNKNOWN_ROOM
    point_of = rt.geo.furniture_point
    entities = list(_furniture_voters(rt, graph.furniture_room))
    for belief in graph.objects.values():
        if belief.held_by is not None:
            entities.append((rt.position(belief.held_by), None))
        elif belief.furniture is not None:
            entities.append((point_of[belief.furniture], None))
    return channel.estimated_room(rt.position(agent_id) if point is None else point, entities)


_Voters = tuple[tuple[Point, str | None], ...]


def _furniture_voters(rt: Runtime, furniture_room: dict[str, str]) -> _Voters:
    """The graph's furniture that is not a floor, at its point, in graph order.

    A graph's furniture is known from the start and never changes, so the list is built
    once per episode (kept on the runtime, checked against the graph's own dict).
    """
    found = rt.voters
    if found is None or found[0] is not furniture_room or found[1] != len(furniture_room):
        placed = rt.geo.placed_point
        voters = tuple(
            (at, room) for f, room in furniture_room.items() if (at := placed.get(f)) is not None
        )
        found = rt.voters = (furniture_room, len(furniture_room), voters)
    return found[2]
