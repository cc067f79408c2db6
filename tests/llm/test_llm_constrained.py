"""Constrained decoding: the enum of well-formed calls, its bound, the schema and its dialects."""

from __future__ import annotations

from pathlib import Path

from cpartnr.agents.llm.constrained import (
    MAX_CHOICES,
    action_choices,
    action_schema,
    response_format,
)
from cpartnr.io import load_json_model
from cpartnr.protocol.actions import parse_call
from cpartnr.protocol.agent import HUMAN, ROBOT, EpisodeView
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph
from cpartnr.sim.tools import tool_specs
from cpartnr.tasks.models import load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"
MSG = "SendMessageTool[<message>]"


def view(agent_id: str = ROBOT, condition: str = "opaque") -> EpisodeView:
    scene = load_json_model(Scene, DATA / "tiny_scene.json")
    episode = load_episodes(DATA / "tiny_episodes.jsonl")[0]
    return EpisodeView(
        episode.episode_id,
        agent_id,
        episode.instruction,
        episode.evaluation,
        tool_specs(agent_id, condition),
        condition,
        scene,
        Geometry(scene),
    )


def graph(agent_id: str = ROBOT, *, holding: bool = False) -> WorldGraph:
    g = WorldGraph.from_scene(view().scene, agent_id)
    g.objects["book_2"] = ObjectBelief("book", furniture="table_5", relation="on")
    g.objects["cup_0"] = (
        ObjectBelief("cup", held_by=agent_id)
        if holding
        else ObjectBelief("cup", furniture="counter_0", relation="on")
    )
    return g


def test_the_robots_choices_are_its_tools_on_its_own_names() -> None:
    v, g = view(ROBOT), graph(ROBOT)
    choices = action_choices(v, g, room="kitchen_1", message_choice=MSG)
    assert choices[:3] == ["Done[]", "Wait[]", MSG]
    assert len(choices) == len(set(choices))
    assert "Explore[bedroom_1]" in choices and "Navigate[table_5]" in choices
    assert "Pick[cup_0]" in choices and "Navigate[cup_0]" in choices
    articulated = {f.id for f in v.scene.all_furniture if f.articulated}
    assert {c[5:-1] for c in choices if c.startswith("Open[")} == articulated
    assert articulated and len(articulated) < len(v.scene.all_furniture)
    assert not any(c.startswith(("Clean[", "Rearrange[", "Place[")) for c in choices)
    for choice in choices:
        if choice == MSG:
            continue
        action = parse_call(choice)
        assert action.error is None and action.tool in v.tool_names
        assert all(g.knows(a) for a in action.args if a not in ("on", "within", "None"))


def test_place_follows_what_each_furniture_supports() -> None:
    choices = action_choices(view(ROBOT), graph(ROBOT, holding=True), message_choice=MSG)
    places = [c for c in choices if c.startswith("Place[")]
    assert "Place[cup_0, within, fridge_3, None, None]" in places
    assert "Place[cup_0, on, fridge_3, None, None]" not in places
    assert "Place[cup_0, on, cabinet_2, None, None]" in places
    assert "Place[cup_0, within, cabinet_2, None, None]" in places
    assert "Place[cup_0, on, table_5, next_to, book_2]" in places
    assert "Pick[cup_0]" not in choices


def test_the_human_gets_state_skills_and_no_channel_means_no_message() -> None:
    choices = action_choices(view(HUMAN, "no_message"), graph(HUMAN), message_choice=MSG)
    assert "Clean[cup_0]" in choices and "PowerOn[book_2]" in choices
    assert MSG not in choices and not any("SendMessageTool" in c for c in choices)


def test_the_list_is_bounded_and_cut_from_the_least_useful_end() -> None:
    v, g = view(HUMAN), graph(HUMAN, holding=True)
    for i in range(200):
        g.objects[f"thing_{i:03d}"] = ObjectBelief("thing", furniture="table_5", relation="on")
    full = action_choices(v, g, message_choice=MSG, limit=10_000)
    assert len(full) > MAX_CHOICES
    bounded = action_choices(v, g, message_choice=MSG)
    assert len(bounded) == MAX_CHOICES
    assert bounded == full[:MAX_CHOICES]
    assert bounded[:3] == ["Done[]", "Wait[]", MSG]
    assert "Explore[kitchen_1]" in bounded and "Navigate[thing_199]" not in bounded


def test_furniture_of_the_agents_room_comes_first_among_navigate() -> None:
    choices = action_choices(view(ROBOT), graph(ROBOT), room="bedroom_1", message_choice=MSG)
    navigate_furniture = [
        c for c in choices if c.startswith("Navigate[") and c[9:-1] in view().scene.furniture_by_id
    ]
    assert navigate_furniture[:3] == [
        "Navigate[floor_bedroom_1]",
        "Navigate[bed_7]",
        "Navigate[chest_of_drawers_8]",
    ]


def test_the_schema_and_its_two_dialects() -> None:
    schema = action_schema(["Done[]", MSG], with_message=True)
    assert schema["required"] == ["thought", "action", "message"]
    assert schema["properties"]["action"]["enum"] == ["Done[]", MSG]
    assert schema["additionalProperties"] is False
    assert action_schema(["Done[]"], with_message=False)["required"] == ["thought", "action"]
    assert response_format(schema, "json_object") == {"type": "json_object", "schema": schema}
    openai = response_format(schema, "json_schema")
    assert openai["type"] == "json_schema" and openai["json_schema"]["schema"] == schema
