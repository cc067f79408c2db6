"""The tools each agent has in a condition, read off the skill records of :mod:`cpartnr.rules`.

Who has which tool, its call syntax and its description live in the records
(docs/semantics.md, "Agents and skills"); this module lists them for the engine and the
prompts.
"""

from __future__ import annotations

from cpartnr.protocol.conditions import Condition
from cpartnr.protocol.tools import ToolSpec
from cpartnr.rules import DONE_TOOL, MESSAGE_TOOL, SKILLS, tools_of

__all__ = [
    "DONE_TOOL",
    "MESSAGE_TOOL",
    "SPEC_BY_NAME",
    "describe_tools",
    "tool_names",
    "tool_specs",
]

SPEC_BY_NAME: dict[str, ToolSpec] = {name: skill.spec for name, skill in SKILLS.items()}


def tool_specs(agent_id: str, condition: Condition) -> tuple[ToolSpec, ...]:
    """The tools of an agent in a condition: sorted by name, ``Done`` last."""
    return tuple(SPEC_BY_NAME[skill.name] for skill in tools_of(agent_id, condition))


def tool_names(agent_id: str, condition: Condition) -> tuple[str, ...]:
    """The tool names of an agent in a condition: sorted, ``Done`` last."""
    return tuple(skill.name for skill in tools_of(agent_id, condition))


def describe_tools(agent_id: str, condition: Condition) -> str:
    """The tool list as a prompt shows it: ``- Navigate[<...>]: description`` per line."""
    return "\n".join(f"- {s.usage}: {s.description}" for s in tool_specs(agent_id, condition))
