"""What one episode leaves behind: its actions, messages, metrics and event log.

Plain dataclasses, built in the engine's inner loop without validation; ``to_dict``
gives the ``cpartnr play --json`` shapes (schemas.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.sim.events import EventLog
from cpartnr.tasks.state import WorldState

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject


@dataclass
class ActionRecord:
    """One action of one agent.

    ``observation`` is the full text the agent got after it (result, then messages); for
    ``Done[]`` that is the wake-up text if a message woke it (``end_step`` is then the wake
    step), else empty. An action still running when the episode ends is not kept.
    """

    agent: str
    action: str
    start_step: int
    end_step: int = 0
    result: str = ""
    observation: str = ""
    success: bool = False
    ended: bool = False

    def to_dict(self) -> JSONObject:
        """The ``play --json`` form."""
        return {
            "agent": self.agent,
            "action": self.action,
            "start_step": self.start_step,
            "end_step": self.end_step,
            "result": self.result,
            "observation": self.observation,
        }


@dataclass
class MessageRecord:
    """One ``SendMessageTool`` call: the text as delivered, who got it, the sender's feedback."""

    sender: str
    step: int
    text: str
    delivered_to: list[str]
    feedback: str
    reason: str

    def to_dict(self) -> JSONObject:
        """The ``play --json`` form."""
        return {
            "sender": self.sender,
            "step": self.step,
            "text": self.text,
            "delivered_to": list(self.delivered_to),
            "feedback": self.feedback,
        }


@dataclass
class MessageMetrics:
    """The ``SendMessageTool`` calls of both agents, and what became of them."""

    attempted: int = 0
    delivered: int = 0
    failed: int = 0
    failed_by_reason: dict[str, int] = field(default_factory=dict)


@dataclass
class EpisodeMetrics:
    """The figures of one episode (docs/semantics.md, "Metrics of one episode").

    Named and nested as in a ``results.jsonl`` line, which is built from them field for
    field (:meth:`cpartnr.runner.records.ResultRecord.of_episode`); ``planning_cycles`` is
    keyed by agent id.
    """

    success: bool = False
    percent_complete: float = 0.0
    sim_steps: int = 0
    truncated: bool = False
    planning_cycles: dict[str, int] = field(default_factory=dict)
    messages: MessageMetrics = field(default_factory=MessageMetrics)
    dialogue_length: int = 0
    wake_ups: int = 0
    robot_share: float | None = None


@dataclass
class EpisodeOutcome:
    """Everything an episode produced.

    ``error`` is set (and ``status`` is ``error``) when an agent's ``act`` raised an
    :class:`~cpartnr.errors.InfrastructureError`; the metrics then cover what happened
    before it. ``world_graphs`` are the agents' final beliefs.
    """

    episode_id: str
    condition: str
    actions: list[ActionRecord]
    messages: list[MessageRecord]
    metrics: EpisodeMetrics
    events: EventLog
    final_state: WorldState
    world_graphs: dict[str, WorldGraph]
    error: str | None = None

    @property
    def status(self) -> str:
        """``ok``, or ``error`` after an infrastructure failure."""
        return "ok" if self.error is None else "error"

    def to_dict(self) -> JSONObject:
        """The ``cpartnr play --json`` object (schemas.md)."""
        m = self.metrics
        return {
            "episode_id": self.episode_id,
            "condition": self.condition,
            "actions": [a.to_dict() for a in self.actions],
            "messages": [msg.to_dict() for msg in self.messages],
            "metrics": {
                "success": m.success,
                "percent_complete": m.percent_complete,
                "sim_steps": m.sim_steps,
                "planning_cycles": dict(m.planning_cycles),
            },
        }
