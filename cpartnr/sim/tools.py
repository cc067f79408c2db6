"""The tools each agent has, with their call syntax and a one-line description for prompts.

Both agents have the motor skills, Wait and Done; only the human has the state skills
(Clean, Fill, Pour, PowerOn, PowerOff); ``SendMessageTool`` exists in every condition but
``no_message`` (semantics.md, "Agents and skills"). Descriptions are in our own words.
"""

from __future__ import annotations

from dataclasses import dataclass

from cpartnr.protocol.agent import HUMAN

MESSAGE_TOOL = "SendMessageTool"
DONE_TOOL = "Done"
HUMAN_ONLY = frozenset({"Clean", "Fill", "Pour", "PowerOn", "PowerOff"})
"""The state skills: the robot lacks them (calling one gives ``Tool "Clean" not found``)."""


@dataclass(frozen=True)
class ToolSpec:
    """One tool: its name, how to call it, what it does, and how many arguments it takes."""

    name: str
    usage: str
    description: str
    min_args: int
    max_args: int


TOOL_SPECS: tuple[ToolSpec, ...] = (
    ToolSpec(
        "Navigate",
        "Navigate[<room, furniture or object>]",
        "Walk to a room, a furniture, or the furniture an object stands on.",
        1,
        1,
    ),
    ToolSpec(
        "Explore",
        "Explore[<room>]",
        "Walk past every furniture of a room and look at what is on and in it.",
        1,
        1,
    ),
    ToolSpec(
        "Pick",
        "Pick[<object>]",
        "Take an object into the gripper; stand at its furniture; one object at a time.",
        1,
        1,
    ),
    ToolSpec(
        "Place",
        "Place[<object>, <on/within>, <furniture>, <next_to or None>, <reference object or None>]",
        "Put the held object on or inside a furniture you stand at, optionally next to another.",
        5,
        5,
    ),
    ToolSpec(
        "Rearrange",
        "Rearrange[<object>, <on/within>, <furniture>, <next_to or None>, "
        "<reference object or None>]",
        "Go to an object, pick it, carry it to a furniture and place it there.",
        5,
        5,
    ),
    ToolSpec("Open", "Open[<furniture>]", "Open an articulated furniture you stand at.", 1, 1),
    ToolSpec("Close", "Close[<furniture>]", "Close an articulated furniture you stand at.", 1, 1),
    ToolSpec(
        "Clean", "Clean[<object>]", "Clean an object within reach (some need a faucet).", 1, 1
    ),
    ToolSpec(
        "Fill", "Fill[<object>]", "Fill an object with water at a furniture with a faucet.", 1, 1
    ),
    ToolSpec("Pour", "Pour[<object>]", "Pour from the held, filled object into another one.", 1, 1),
    ToolSpec("PowerOn", "PowerOn[<object>]", "Switch on an object within reach.", 1, 1),
    ToolSpec("PowerOff", "PowerOff[<object>]", "Switch off an object within reach.", 1, 1),
    ToolSpec("Wait", "Wait[]", "Do nothing for a while.", 0, 0),
    ToolSpec(
        MESSAGE_TOOL,
        "SendMessageTool[<message>]",
        "Send a message in natural language to the other agent.",
        1,
        1,
    ),
    ToolSpec(DONE_TOOL, "Done[]", "Stop: you think the task is finished.", 0, 0),
)
SPEC_BY_NAME: dict[str, ToolSpec] = {spec.name: spec for spec in TOOL_SPECS}


def tool_specs(agent_id: str, condition: str) -> tuple[ToolSpec, ...]:
    """The tools of an agent in a condition: sorted by name, ``Done`` last."""
    out = [
        spec
        for spec in TOOL_SPECS
        if spec.name != DONE_TOOL
        and (agent_id == HUMAN or spec.name not in HUMAN_ONLY)
        and (condition != "no_message" or spec.name != MESSAGE_TOOL)
    ]
    out.sort(key=lambda spec: spec.name)
    out.append(SPEC_BY_NAME[DONE_TOOL])
    return tuple(out)


def tool_names(agent_id: str, condition: str) -> tuple[str, ...]:
    """The tool names of an agent in a condition: sorted, ``Done`` last."""
    return tuple(spec.name for spec in tool_specs(agent_id, condition))


def describe_tools(agent_id: str, condition: str) -> str:
    """The tool list as a prompt shows it: ``- Navigate[<...>]: description`` per line."""
    return "\n".join(f"- {s.usage}: {s.description}" for s in tool_specs(agent_id, condition))
