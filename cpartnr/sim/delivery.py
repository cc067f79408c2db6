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

Messages still in flight when every agent is Done are lost.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field

import simpy

from cpartnr.protocol.tools import FailureKind, MessageFeedback
from cpartnr.rules import FAILURE_PREFIX
from cpartnr.sim import channel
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
        exhausted: the agent used its planning cycles: it is Done for good.
        wake: the event a delivered message triggers to wake the Done agent.
        process: the agent's SimPy process (its actions run in it).
        record: the agent's current (or last) action.
    """

    agent_id: str
    inbox: list[str] = field(default_factory=list)
    done: bool = False
    exhausted: bool = False
    wake: simpy.Event | None = None
    process: simpy.Process | None = None
    record: ActionRecord | None = None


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

    def send(self, sender: Party, text: str) -> SkillResult:
        """Apply the channel's rules to one ``SendMessageTool[text]`` now; the sender's outcome.

        Every other agent gets its own :func:`~cpartnr.sim.channel.decide`; the feedback
        is the last recipient's (there is one with two agents). An empty text fails with
        ``Unexpected failure! - ...``.
        """
        rt, cfg, sender_id = self.rt, self.config, sender.agent_id
        delivered_to: list[str] = []
        feedback, success, body = "", False, text.strip()
        reason: channel.Reason = "empty"
        told: MessageFeedback | None = None
        for other in self.parties.values():
            if other is sender:
                continue
            delivery = self._decide(sender_id, other, text)
            feedback = channel.feedback_text(
                cfg.condition, delivery, range_m=cfg.range, preset=cfg.feedback_preset
            )
            told = channel.feedback_kind(cfg.condition, delivery, preset=cfg.feedback_preset)
            reason, body, success = delivery.reason, delivery.text, delivery.delivered
            if delivery.delivered:
                delivered_to.append(other.agent_id)
                self._deliver_later(other, sender_id, delivery.text)
            elif reason != "empty":
                self.log.message_lost(
                    step=rt.now, sender=sender_id, recipient=other.agent_id, reason=reason
                )
        if reason == "empty":
            feedback = FAILURE_PREFIX + feedback
        self._count(sender_id, body, delivered_to, feedback, reason)
        kind: FailureKind | None = "message_empty" if reason == "empty" else None
        return SkillResult(feedback, success, kind, told)

    def _decide(self, sender_id: str, other: Party, text: str) -> channel.Delivery:
        """The rule's verdict for one recipient, measured now."""
        rt, cfg = self.rt, self.config
        return channel.decide(
            text,
            recipient=other.agent_id,
            sender_room=rt.room(sender_id),
            recipient_room=rt.room(other.agent_id),
            distance_m=self._distance(sender_id, other.agent_id),
            range_m=cfg.range,
            recipient_done=other.done,
            wake_up=cfg.wake_up and not other.exhausted,
            loss_draw=self.rng.random() if cfg.loss_probability > 0 else None,
            loss_probability=cfg.loss_probability,
            max_chars=cfg.max_chars,
        )

    def _distance(self, a: str, b: str) -> float:
        """The agents' distance as the range metric measures it."""
        rt = self.rt
        pa, pb = rt.position(a), rt.position(b)
        if self.config.range_metric == "geodesic":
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

    def _deliver_later(self, party: Party, sender: str, text: str) -> None:
        """Deliver now, or ``latency`` steps from now."""
        if self.config.latency == 0:
            self._deliver(party, sender, text)
            return
        timer = self.rt.env.timeout(self.config.latency)
        timer.callbacks.append(lambda _event: self._deliver(party, sender, text))

    def _deliver(self, party: Party, sender: str, text: str) -> None:
        """Put the message in the inbox, wake a Done recipient, cut an interruptible action."""
        if all(p.done for p in self.parties.values()):
            return  # the episode is over: the message is lost
        party.inbox.append(channel.message_line(sender, text))
        self.log.message_delivered(
            step=self.rt.now, recipient=party.agent_id, sender=sender, text=text
        )
        if party.wake is not None and not party.wake.triggered and self.config.wake_up:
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
