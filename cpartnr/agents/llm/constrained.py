"""Constrained action decoding: the answer is JSON whose action is one of a fixed list.

The list holds the calls that are well-formed for this agent now: its own tools applied
to the names in its own world graph (rooms, furniture, the objects it has seen), plus one
choice that sends the free-text ``message`` field. Place offers only the relations a
furniture supports and Open/Close only articulated furniture (the house, unlike the
objects, is known to every agent from the start, schemas.md). Rearrange is not offered:
Navigate, Pick and Place cover it, and its five arguments would multiply the list.

The list is bounded by :data:`MAX_CHOICES`: groups are added in priority order (Done,
Wait, message, Explore and Navigate to rooms, Pick, Place, Open/Close, the human's state
skills, Navigate to furniture in the agent's room, then elsewhere, then to objects) and
the first group that does not fit is cut, so what is left out is the least useful.
"""

from __future__ import annotations

import json
from typing import Literal

from cpartnr.protocol.actions import MESSAGE_TOOL, Action, parse_call
from cpartnr.protocol.agent import EpisodeView
from cpartnr.scene.models import Furniture
from cpartnr.scene.worldgraph import WorldGraph

MAX_CHOICES = 300
MAX_THOUGHT_CHARS = 240
MAX_MESSAGE_CHARS = 200
STATE_TOOLS = ("Clean", "Fill", "Pour", "PowerOn", "PowerOff")


def action_choices(
    view: EpisodeView,
    world: WorldGraph,
    *,
    room: str = "",
    message_choice: str = "SendMessageTool[<message>]",
    limit: int = MAX_CHOICES,
) -> list[str]:
    """The calls offered to the agent now, in priority order, at most ``limit``.

    Args:
        view: the agent's episode view (its tools, the house's furniture).
        world: the agent's own world graph.
        room: the room the agent stands in (its furniture come first among Navigate).
        message_choice: the choice that stands for SendMessageTool with the message field.
        limit: the bound on the list.
    """
    tools = set(view.tool_names)
    if not view.has_channel:
        tools.discard(MESSAGE_TOOL)
    furniture = view.scene.furniture_by_id
    rooms = list(world.furniture_of_room)
    all_furniture = [f for r in rooms for f in world.furniture_of_room[r]]
    here = [f for f in all_furniture if world.furniture_room.get(f) == room]
    elsewhere = [f for f in all_furniture if world.furniture_room.get(f) != room]
    objects = sorted(world.objects)
    held = [o for o in objects if world.objects[o].held_by == world.owner]
    placed = [o for o in objects if world.objects[o].furniture is not None]
    groups: list[list[str]] = [
        _calls("Done", tools, [""]),
        _calls("Wait", tools, [""]),
        [message_choice] if MESSAGE_TOOL in tools else [],
        _calls("Explore", tools, rooms),
        _calls("Navigate", tools, rooms),
        _calls("Pick", tools, placed),
        _places(tools, world, held, all_furniture, furniture),
        *(
            _calls(tool, tools, [f for f in all_furniture if _articulated(furniture, f)])
            for tool in ("Open", "Close")
        ),
        *(_calls(tool, tools, objects) for tool in STATE_TOOLS),
        _calls("Navigate", tools, here),
        _calls("Navigate", tools, elsewhere),
        _calls("Navigate", tools, objects),
    ]
    return _bounded(groups, limit)


def _calls(tool: str, tools: set[str], args: list[str]) -> list[str]:
    return [f"{tool}[{arg}]" for arg in args] if tool in tools else []


def _articulated(furniture: dict[str, Furniture], name: str) -> bool:
    item = furniture.get(name)
    return bool(item is not None and item.articulated)


def _places(
    tools: set[str],
    world: WorldGraph,
    held: list[str],
    all_furniture: list[str],
    furniture: dict[str, Furniture],
) -> list[str]:
    if "Place" not in tools:
        return []
    calls = []
    for obj in held:
        for name in all_furniture:
            item = furniture.get(name)
            for relation in item.supports if item is not None else ("on",):
                calls.append(f"Place[{obj}, {relation}, {name}, None, None]")
                for ref in sorted(world.objects):
                    if ref != obj and world.objects[ref].furniture == name:
                        calls.append(f"Place[{obj}, {relation}, {name}, next_to, {ref}]")
    return calls


def _bounded(groups: list[list[str]], limit: int) -> list[str]:
    out: list[str] = []
    seen: set[str] = set()
    for group in groups:
        for call in group:
            if call in seen:
                continue
            if len(out) >= limit:
                return out
            seen.add(call)
            out.append(call)
    return out


def action_schema(choices: list[str], with_message: bool) -> dict[str, object]:
    """The JSON schema of an answer: a bounded thought, an action from the list, a message."""
    properties: dict[str, object] = {
        "thought": {"type": "string", "maxLength": MAX_THOUGHT_CHARS},
        "action": {"type": "string", "enum": choices},
    }
    if with_message:
        properties["message"] = {"type": "string", "maxLength": MAX_MESSAGE_CHARS}
    return {
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


def response_format(
    schema: dict[str, object], style: Literal["json_object", "json_schema"]
) -> dict[str, object]:
    """The request's ``response_format`` for a server dialect.

    ``json_object`` is llama.cpp's (llama-cpp-python) form; ``json_schema`` is OpenAI's
    and vLLM's.
    """
    if style == "json_object":
        return {"type": "json_object", "schema": schema}
    return {
        "type": "json_schema",
        "json_schema": {"name": "action", "schema": schema, "strict": True},
    }


def parse_constrained(text: str, *, message_choice: str, error: str) -> Action:
    """Turn a JSON answer into an action; anything else becomes a parse error (never raises).

    A server that ignores the schema may answer any call: it is parsed like a ReAct
    action line, and the engine judges it.
    """
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("action"), str):
        return Action(tool="", raw=text, error=error)
    thought = data.get("thought")
    thought = thought.strip() if isinstance(thought, str) else ""
    choice = data["action"].strip()
    if choice == message_choice:
        message = data.get("message")
        body = message.strip() if isinstance(message, str) else ""
        return Action(tool=MESSAGE_TOOL, args=(body,), raw=text, thought=thought)
    action = parse_call(choice, raw=text, thought=thought)
    if action.error is not None:
        return Action(tool="", raw=text, thought=thought, error=error)
    return action
