"""The contract between the engine and the agents: actions, observations, the episode view.

This package sits at the bottom of cpartnr: the simulator, the agents, the LLM agent and
the environment API all import it, and it imports nothing of ours but the scene and task
models (docs/architecture.md, "Layers").
"""

from cpartnr.protocol.actions import Action, parse_call, parse_react
from cpartnr.protocol.agent import (
    AGENT_IDS,
    HUMAN,
    ROBOT,
    Agent,
    AgentUsage,
    EpisodeView,
    Observation,
    partner_of,
)
from cpartnr.protocol.tools import FailureKind, FeedbackKind, MessageFeedback, ToolSpec

__all__ = [
    "AGENT_IDS",
    "HUMAN",
    "ROBOT",
    "Action",
    "Agent",
    "AgentUsage",
    "EpisodeView",
    "FailureKind",
    "FeedbackKind",
    "MessageFeedback",
    "Observation",
    "ToolSpec",
    "parse_call",
    "parse_react",
    "partner_of",
]
