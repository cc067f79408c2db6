"""What the compiler puts in a problem: places, walks (split past 600 steps), facts."""

from __future__ import annotations

import asyncio
from typing import Any

from cpartnr.agents import registry
from cpartnr.agents.oracle import OracleAgent
from cpartnr.planning import DomainModel, PlanStatus, build_schedule, compile_task, solve_episode
from cpartnr.planning.compile import AGENTS, start_name, state_facts
from cpartnr.planning.formula import Atom
from cpartnr.planning.steps import NAVIGATE_LIMIT
from cpartnr.runner.oracle import replay_schedule
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode
from cpartnr.tasks.state import WorldState

LONG_HOUSE = {
    "scene_id": "long_house",
    "rooms": [
        {"id": "gallery_1", "type": "hallway", "x": 0.0, "y": 0.0, "width": 30.0, "depth": 5.0},
        {"id": "gallery_2", "type": "hallway", "x": 30.0, "y": 0.0, "width": 30.0, "depth": 5.0},
    ],
    "doors": [{"rooms": ["gallery_1", "gallery_2"], "x": 30.0, "y": 2.5}],
    "furniture": [
        {"id": "shelf_0", "type": "shelves", "room": "gallery_1", "x": 1.0, "y": 2.5},
        {"id": "table_1", "type": "table", "room": "gallery_2", "x": 59.0, "y": 2.5},
    ],
}


def _episode(props: list[dict[str, Any]], objects: list[dict[str, Any]], scene: str) -> Episode:
    return Episode.model_validate(
        {
            "episode_id": "compile_test",
            "scene_id": scene,
            "instruction": "test",
            "objects": objects,
            "agents": {"agent_0": {"x": 2.0, "y": 2.5}, "agent_1": {"x": 3.0, "y": 2.5}},
            "evaluation": {"propositions": props},
        }
    )


def test_a_walk_past_600_steps_is_split_and_the_replay_succeeds(domain: DomainModel) -> None:
    scene = Scene.model_validate(LONG_HOUSE)
    book = [{"id": "book_0", "type": "book", "on": "shelf_0"}]
    goal = {
        "function": "is_on_top",
        "args": {"object_handles": ["book_0"], "receptacle_handles": ["table_1"]},
    }
    episode = _episode([goal], book, "long_house")
    task = compile_task(scene, episode)
    legs = task.nav.legs("shelf_0", "table_1")
    # 58 m straight would take 706 steps; through a room's centre: 14 m (178) + 44 m (538).
    assert len(legs) == 2 and legs[-1][0] == "table_1"
    assert legs[0][0] in ("floor_gallery_1", "floor_gallery_2")
    assert all(steps <= NAVIGATE_LIMIT for _, steps in legs)
    assert task.nav.cost[("shelf_0", "table_1")] == 716
    result = solve_episode(scene, episode, search="lmcut", domain=domain)
    assert result.status == PlanStatus.SOLVED and result.cost_steps == 22 + 2 + 716 + 2
    schedule = build_schedule(task, result.plan)
    outcome, failures = asyncio.run(replay_schedule(scene, episode, schedule))
    assert failures == [] and outcome.metrics.success
    walks = [a.action for a in outcome.actions if a.action.startswith("Navigate")]
    assert len(walks) == 3 and walks[-1] == "Navigate[table_1]"


def test_the_places_of_a_problem(tiny_scene: Scene) -> None:
    objects: list[dict[str, Any]] = [
        {"id": "cup_0", "type": "cup", "on": "counter_0", "states": {"is_clean": False}},
        {"id": "book_1", "type": "book", "on": "sofa_6", "states": {"is_clean": False}},
        {"id": "vase_2", "type": "vase", "on": "bed_7"},
    ]
    props = [
        {
            "function": "is_in_room",
            "args": {"object_handles": ["book_1"], "room_ids": ["living_room_1"]},
        },
        {"function": "is_on_floor", "args": {"object_handles": ["cup_0"]}},
        {"function": "is_clean", "args": {"object_handles": ["cup_0"]}},
    ]
    task = compile_task(tiny_scene, _episode(props, objects, "tiny_house"))
    assert set(task.items) == {"cup_0", "book_1"}  # the vase plays no part
    # The living room: its floor and, by its one door (9, 2.5), the nearest furniture.
    assert {"floor_living_room_1", "table_5"} <= set(task.furniture)
    assert "sink_1" in task.furniture  # cleaning a cup needs the faucet
    # Floors only of rooms the plan visits anyway: not the bedroom's.
    assert "floor_kitchen_1" in task.furniture and "floor_bedroom_1" not in task.furniture
    world = WorldState.initial(tiny_scene, task.episode)
    facts = set(state_facts(task, world, {a: start_name(a) for a in AGENTS}))
    assert Atom("cleanable", ("cup_0",)) in facts and Atom("dry-cleanable", ("cup_0",)) not in facts
    assert Atom("dry-cleanable", ("book_1",)) in facts
    assert Atom("state-skills", ("agent_1",)) in facts
    assert Atom("state-skills", ("agent_0",)) not in facts


def test_the_registry_makes_an_oracle_agent(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_move"]
    result = solve_episode(tiny_scene, episode, domain=domain)
    schedule = build_schedule(compile_task(tiny_scene, episode), result.plan)
    agent = registry.make("oracle", "agent_0", schedule=schedule)
    assert isinstance(agent, OracleAgent) and agent.agent_id == "agent_0"
