"""Agents: the protocol, the action syntax and the registered kinds."""

from cpartnr.agents.actions import Action, parse_call, parse_react
from cpartnr.agents.base import AGENT_IDS, HUMAN, ROBOT, Agent, EpisodeView, Observation

__all__ = [
    "AGENT_IDS",
    "HUMAN",
    "ROBOT",
    "Action",
    "Agent",
    "EpisodeView",
    "Observation",
    "parse_call",
    "parse_react",
]
