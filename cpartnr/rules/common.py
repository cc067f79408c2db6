"""What every skill shares: result texts, the walk formula, reach, and the call checks.

The rules of docs/semantics.md, "Agents and skills", as data: numbers and texts live here
and in :mod:`cpartnr.rules.skills` only; the simulator executes them and the planner
compiles from them. Failure texts are the original's where it has one; the ones marked
*ours* fill gaps where the original has no text we could match.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cpartnr.protocol.tools import FailureKind

SUCCESS = "Successful execution!"
FAILURE_PREFIX = "Unexpected failure! - "

TURN_STEPS = 10
"""Steps of turning before every walk (docs/semantics.md: 10 + 12 per metre)."""
STEPS_PER_METRE = 12
"""An agent walks 1/12 m per step (linear speed 10 over control rate 120)."""
_EPS = 1e-9
FAILED_STEPS = 1
"""A skill that fails while running takes one step: the original reports the failure from
the act that found it, and that act is an env step (O tools/motor_skills/skill.py:162-173)."""
CALL_STEPS = 0
"""A call that cannot start (unknown tool, wrong arguments, a name not in the graph) takes
no step: the original answers it before any env step (O tools/motor_skills/
motor_skill_tool.py:109-140, agent/agent.py:196-199)."""
REACH = 2.0
"""Pick, Place, Open and Close need the agent within this many metres of the furniture."""
STATE_REACH = 1.5
"""Clean, Fill, Pour, PowerOn and PowerOff need the agent this close to the object."""
FAUCET_TYPES = frozenset(
    {"cup", "plate", "bowl", "glass", "mug", "pan", "pot", "kettle", "jug", "pitcher", "teapot"}
)
"""Object types that need water to be cleaned: Clean needs the agent at a faucet
(docs/semantics.md: cups, plates, bowls, ...). Our list of kitchen vessels and dishes."""


def walk_steps(length_m: float) -> int:
    """Steps of a walk of ``length_m`` metres: the ceiling of 10 + 12 per metre.

    A tiny epsilon keeps float noise (6.5 m -> 88.00000000001) from adding a step.
    """
    return math.ceil(TURN_STEPS + STEPS_PER_METRE * length_m - _EPS)


@dataclass(frozen=True)
class Reason:
    """Why one action failed: the structured kind and the text the agent reads."""

    kind: FailureKind
    text: str
    runtime: bool = True
    """A skill-runtime failure (prefixed, one step) or a call failure (bare, no step)."""


@dataclass(frozen=True)
class Failure:
    """A precondition's failure: its kind and its text (a template with ``{fields}``)."""

    kind: FailureKind
    text: str
    key: str = ""
    """The name a record looks it up by, where two failures of one record share a kind."""
    runtime: bool = True
    """Whether it is a skill-runtime failure (``Unexpected failure! - `` prefix, 1 step)
    rather than a call failure (no prefix, 0 steps: original-behaviour of O skill.py:171)."""

    @property
    def name(self) -> str:
        """The lookup name: ``key``, else the kind."""
        return self.key or self.kind

    def reason(self, **fields: object) -> Reason:
        """The failure with its template filled (unused fields are ignored)."""
        return Reason(self.kind, self.text.format(**fields), self.runtime)


TOOL_NOT_FOUND = Failure("tool_not_found", 'Tool "{name}" not found', runtime=False)
"""The original's text, without prefix (O agent/agent.py:196-199)."""
WRONG_USE = Failure("wrong_use", "Wrong use of API for {tool}. Please use {usage}", runtime=False)
"""Ours: a wrong argument count for any tool but Place and Rearrange."""
PLACE_API = Failure(
    "wrong_use",
    "Wrong use of API for place or rearrange. Please use [<object_to_be_moved>, "
    "<spatial_relation>, <furniture/floor to be placed>, <spatial_constraint> "
    "(Optional - None otherwise), <reference_object> (Optional - None otherwise)]",
    runtime=False,
)
"""The original's Place text (a set_target ValueError, O place/oracle_place_skill.py)."""
REARRANGE_API = Failure(
    "wrong_use",
    "Wrong use of API for rearrange tool, Please rearrange[<object_to_be_moved>, "
    "<spatial_relation>, <furniture_to_be_placed>, <spatial_constraint>, <reference_object>]",
    runtime=False,
)
"""The original's Rearrange text (O rearrange/oracle_rearrange_skill.py:141-144)."""
NOT_IN_GRAPH = Failure(
    "not_in_graph",
    "Node with name {name} not present in the graph. Use the appropriate tool to get a valid name.",
    runtime=False,
)
"""The original's text with our fixed hint in place of its random one (O motor_skill_tool.py:
109-140)."""
TIMEOUT = "Skill took too long to finish."
"""The original's text of a skill past its limit (O tools/motor_skills/skill.py:184-194)."""
CALL_FAILURES = (TOOL_NOT_FOUND, WRONG_USE, NOT_IN_GRAPH)
"""The checks of every call, in order: the tool exists for the agent, its argument count
(or shape, see each record's ``wrong_use``), every name is in the agent's world graph."""


def is_none(word: str) -> bool:
    """Whether an optional Place argument is given as None."""
    return word.lower() == "none"


def place_args_ok(args: tuple[str, ...]) -> bool:
    """Whether Place/Rearrange arguments have the original's shape (5, known words)."""
    if len(args) != 5:
        return False
    _, relation, _, constraint, ref = args
    if relation not in ("on", "within"):
        return False
    if is_none(constraint):
        return is_none(ref)
    return constraint == "next_to" and not is_none(ref)
