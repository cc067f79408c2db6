"""What the page of a decision shows: the agent's observation and its own knowledge, as JSON.

:func:`decision_state` is the only door from an episode to the page. It reads the
:class:`~cpartnr.protocol.agent.EpisodeView` (the house, the instruction, the tools: what
every agent is told before it starts) and the :class:`~cpartnr.protocol.agent.Observation`
(the result, the messages, the send's feedback, the agent's own world graph) and nothing
else: never the true state, never the partner's graph. The floor plan is the viewer's data
of the house (:func:`cpartnr.view.episode.scene_data`) with the objects where the agent's
graph believes them. The tool pickers are the calls an LLM agent would be offered
(:func:`cpartnr.agents.llm.constrained.action_choices`), so they name only known entities.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from cpartnr.agents.llm.constrained import action_choices
from cpartnr.agents.llm.prompt import Opening, PromptSet, Turn
from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.protocol.agent import EpisodeView, Observation
from cpartnr.protocol.conditions import has_channel
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.view.episode import scene_data

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONLike

MESSAGE_CHOICE = "SendMessageTool[<message>]"
REARRANGE = "Rearrange"
CHOICE_LIMIT = 5000
"""Enough for every call in the largest house (the LLM's enum is bounded, the page not)."""
ROLE_NAMES = {"agent_0": "robot", "agent_1": "human"}


def world_data(world: WorldGraph) -> dict[str, JSONLike]:
    """Rooms with their furniture, and the objects seen so far where the graph has them."""
    objects = []
    for name, belief in world.objects.items():
        if belief.held_by is not None:
            where = "held by you" if belief.held_by == world.owner else "held by your partner"
        elif belief.furniture is None:
            where = "heard of, never seen"
        else:
            room = world.furniture_room.get(belief.furniture, "")
            where = f"{belief.relation or 'on'} {belief.furniture} in {room}"
        states = {k: v for k, v in sorted(belief.states.items())}
        objects.append(
            {
                "name": name,
                "type": belief.type,
                "where": where,
                "furniture": belief.furniture if belief.held_by is None else None,
                "held": belief.held_by is not None,
                "states": states,
            }
        )
    return {
        "rooms": [[room, list(furniture)] for room, furniture in world.furniture_of_room.items()],
        "faucets": list(world.faucets),
        "objects": objects,
    }


def plan_data(view: EpisodeView, world: WorldGraph) -> dict[str, JSONLike]:
    """The viewer's floor plan data, limited to the rooms and furniture the graph holds."""
    data = scene_data(view.scene)
    rooms = set(world.furniture_of_room)
    known = set(world.furniture_room)
    data["rooms"] = [r for r in data["rooms"] if r[0] in rooms]
    data["furniture"] = [f for f in data["furniture"] if f[0] in known]
    return data


def rearrange_calls(view: EpisodeView, world: WorldGraph) -> list[str]:
    """Rearrange's calls: a known object not held by the partner, to any known furniture.

    The LLM agent's choices leave Rearrange out (it is Pick and Place in one); a person
    gets it with the supports of each furniture, without a spatial constraint.
    """
    furniture = view.scene.furniture_by_id
    calls = []
    for obj, belief in world.objects.items():
        if belief.unknown or (belief.held_by is not None and belief.held_by != world.owner):
            continue
        for room_furniture in world.furniture_of_room.values():
            for name in room_furniture:
                item = furniture.get(name)
                for relation in item.supports if item is not None else ("on",):
                    calls.append(f"{REARRANGE}[{obj}, {relation}, {name}, None, None]")
    return calls


def tool_choices(view: EpisodeView, observation: Observation) -> list[dict[str, JSONLike]]:
    """Each tool with its calls over known entities (``SendMessageTool`` takes free text)."""
    calls = action_choices(
        view,
        observation.world,
        room=observation.position_room,
        message_choice=MESSAGE_CHOICE,
        limit=CHOICE_LIMIT,
    )
    by_tool: dict[str, list[str]] = {}
    for call in calls:
        if call == MESSAGE_CHOICE:
            continue
        by_tool.setdefault(call.partition("[")[0], []).append(call)
    if REARRANGE in view.tool_names:
        by_tool[REARRANGE] = rearrange_calls(view, observation.world)
    out: list[dict[str, JSONLike]] = []
    for spec in view.tools:
        if spec.name == MESSAGE_TOOL:
            if not has_channel(view.condition):
                continue
            choices: list[str] = []
        else:
            choices = by_tool.get(spec.name, [])
            if spec.max_args == 0:
                choices = [f"{spec.name}[]"]
        out.append(
            {
                "name": spec.name,
                "usage": spec.usage,
                "description": spec.description,
                "calls": choices,
            }
        )
    return out


class LLMText:
    """The prompt an LLM agent in the person's place would read, with their answers as its own.

    The same templates, turns and order as the LLM agent's chat prompt (no history cut).
    """

    def __init__(self, view: EpisodeView, prompts: PromptSet | None = None) -> None:
        self.view = view
        self.prompts = prompts or PromptSet.load()
        self.opening: Opening | None = None
        self.turns: list[Turn] = []
        self.pending: str | None = None

    def text(self, observation: Observation) -> str:
        """The whole prompt at this decision, one ``[role]`` block per chat message."""
        prompts = self.prompts
        if self.opening is None:
            world = observation.world.to_text()
            self.opening = prompts.opening(self.view, "react", world, observation.text)
        elif self.pending is not None:
            self.turns.append(prompts.turn(self.pending, observation))
        self.pending = None
        messages = prompts.chat(self.opening, self.turns)
        return "\n\n".join(f"[{m['role']}]\n{m['content']}" for m in messages)

    def answered(self, action_text: str) -> None:
        """The person's answer, as the history of later prompts shows it."""
        self.pending = self.prompts.answer_text(action_text, "react", cued=False)


def decision_state(
    view: EpisodeView,
    observation: Observation,
    *,
    llm_text: str = "",
    sent: Sequence[str] = (),
    label: str = "",
) -> dict[str, JSONLike]:
    """The page's data of one decision (JSON-able; every text is shown as text).

    Args:
        view: the agent's episode view.
        observation: the observation it decides on.
        llm_text: the prompt an LLM agent would read now.
        sent: the messages this agent sent so far in the episode.
        label: where the person is in their session (``episode 2 of 4``).
    """
    feedback = observation.feedback
    last = observation.last_action
    return {
        "screen": "decision",
        "label": label,
        "episode": view.episode_id,
        "agent": view.agent_id,
        "role": ROLE_NAMES.get(view.agent_id, view.agent_id),
        "partner_role": ROLE_NAMES.get(view.partner_id, view.partner_id),
        "condition": view.condition,
        "instruction": view.instruction,
        "step": observation.step,
        "room": observation.position_room,
        "result": observation.result,
        "last_action": last.text if last is not None else "",
        "last_success": observation.last_success,
        "woken": observation.woken,
        "messages": list(observation.messages),
        "feedback": None
        if feedback is None
        else {"kind": feedback.kind, "partner_room": feedback.partner_room},
        "sent": list(sent),
        "world": world_data(observation.world),
        "plan": plan_data(view, observation.world),
        "tools": tool_choices(view, observation),
        "llm_text": llm_text,
    }
