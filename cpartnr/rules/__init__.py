"""The skill rules, one record per tool: the single home of their texts, numbers and checks.

At the bottom of the layers (docs/architecture.md, "Layers"): it imports only
``cpartnr.protocol``; the simulator executes the records, the planner compiles from them,
prompts show them (docs/semantics.md, "Agents and skills").
"""

from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.rules.common import (
    CALL_FAILURES,
    CALL_STEPS,
    FAILED_STEPS,
    FAILURE_PREFIX,
    FAUCET_TYPES,
    NOT_IN_GRAPH,
    PLACE_API,
    REACH,
    REARRANGE_API,
    STATE_REACH,
    STEPS_PER_METRE,
    SUCCESS,
    TIMEOUT,
    TOOL_NOT_FOUND,
    TURN_STEPS,
    WRONG_USE,
    Failure,
    Reason,
    is_none,
    place_args_ok,
    walk_steps,
)
from cpartnr.rules.skills import (
    DONE_TOOL,
    MESSAGE_STEPS,
    SKILLS,
    Execution,
    Skill,
    tools_of,
)

__all__ = [
    "CALL_FAILURES",
    "CALL_STEPS",
    "DONE_TOOL",
    "FAILED_STEPS",
    "FAILURE_PREFIX",
    "FAUCET_TYPES",
    "MESSAGE_STEPS",
    "MESSAGE_TOOL",
    "NOT_IN_GRAPH",
    "PLACE_API",
    "REACH",
    "REARRANGE_API",
    "SKILLS",
    "STATE_REACH",
    "STEPS_PER_METRE",
    "SUCCESS",
    "TIMEOUT",
    "TOOL_NOT_FOUND",
    "TURN_STEPS",
    "WRONG_USE",
    "Execution",
    "Failure",
    "Reason",
    "Skill",
    "is_none",
    "place_args_ok",
    "tools_of",
    "walk_steps",
]
