"""Fixtures of the simulator tests: the shared tiny house, a corridor house, a play helper."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest

from cpartnr.agents.script import ScriptAgent
from cpartnr.protocol.agent import Agent
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import EpisodeOutcome, play_episode
from cpartnr.sim.runtime import SceneGeometry
from cpartnr.tasks.models import Episode

Play = Callable[..., EpisodeOutcome]


@pytest.fixture(scope="session")
def tiny_geometry(tiny_scene: Scene) -> SceneGeometry:
    return SceneGeometry(tiny_scene)


def make_episode(
    base: Episode,
    *,
    robot: tuple[float, float] | None = None,
    human: tuple[float, float] | None = None,
    **changes: Any,
) -> Episode:
    """A copy of an episode with other agent starts or fields (validated again)."""
    data = base.model_dump()
    if robot is not None:
        data["agents"]["agent_0"] = {"x": robot[0], "y": robot[1]}
    if human is not None:
        data["agents"]["agent_1"] = {"x": human[0], "y": human[1]}
    data.update(changes)
    return Episode.model_validate(data)


@pytest.fixture(scope="session")
def episode_with() -> Callable[..., Episode]:
    return make_episode


def corridor_scene(rooms: int, width: float = 10.0) -> Scene:
    """A row of ``rooms`` rooms ``width`` metres wide, doors in the middle of each wall."""
    data: dict[str, Any] = {
        "scene_id": f"corridor_{rooms}",
        "rooms": [],
        "doors": [],
        "furniture": [],
    }
    for i in range(rooms):
        data["rooms"].append(
            {
                "id": f"hall_{i}",
                "type": "hallway",
                "x": i * width,
                "y": 0.0,
                "width": width,
                "depth": 4.0,
            }
        )
        data["furniture"].append(
            {
                "id": f"table_{i}",
                "type": "table",
                "room": f"hall_{i}",
                "x": i * width + 1.0,
                "y": 2.0,
            }
        )
        if i:
            data["doors"].append(
                {"rooms": [f"hall_{i - 1}", f"hall_{i}"], "x": i * width, "y": 2.0}
            )
    return Scene.model_validate(data)


def corridor_episode(
    scene: Scene, robot: tuple[float, float], human: tuple[float, float]
) -> Episode:
    last = len(scene.rooms) - 1
    return Episode.model_validate(
        {
            "episode_id": f"{scene.scene_id}_move",
            "scene_id": scene.scene_id,
            "instruction": "Bring the cup to the last table.",
            "objects": [
                {"id": "cup_0", "type": "cup", "on": "table_0", "states": {"is_clean": False}}
            ],
            "agents": {
                "agent_0": {"x": robot[0], "y": robot[1]},
                "agent_1": {"x": human[0], "y": human[1]},
            },
            "evaluation": {
                "propositions": [
                    {
                        "function": "is_on_top",
                        "args": {
                            "object_handles": ["cup_0"],
                            "receptacle_handles": [f"table_{last}"],
                        },
                    }
                ]
            },
        }
    )


@pytest.fixture(scope="session")
def corridor() -> Callable[..., tuple[Scene, Episode]]:
    def build(
        rooms: int, robot: tuple[float, float] = (1.0, 1.0), human: tuple[float, float] = (1.0, 3.0)
    ) -> tuple[Scene, Episode]:
        scene = corridor_scene(rooms)
        return scene, corridor_episode(scene, robot, human)

    return build


def play_scripts(
    scene: Scene,
    episode: Episode,
    robot: Sequence[str] | None = None,
    human: Sequence[str] | None = None,
    record_events: bool = True,
    probe: Any = None,
    **options: Any,
) -> EpisodeOutcome:
    agents: dict[str, Agent] = {}
    if robot is not None:
        agents["agent_0"] = ScriptAgent("agent_0", list(robot))
    if human is not None:
        agents["agent_1"] = ScriptAgent("agent_1", list(human))
    # Most scripts name an object at their first decision: they look at the start, and the
    # default (no look before the first step) has its own tests (test_sim_fidelity.py).
    options.setdefault("look_at_start", True)
    return play_episode(
        scene, episode, agents, SimConfig(**options), record_events=record_events, probe=probe
    )


@pytest.fixture
def play(tiny_scene: Scene, tiny_episodes: dict[str, Episode]) -> Play:
    """``play(robot_lines, human_lines, episode="tiny_move", scene=None, **config)``."""

    def run(
        robot: Sequence[str] | None = None,
        human: Sequence[str] | None = None,
        episode: str | Episode = "tiny_move",
        scene: Scene | None = None,
        **options: Any,
    ) -> EpisodeOutcome:
        ep = tiny_episodes[episode] if isinstance(episode, str) else episode
        return play_scripts(scene or tiny_scene, ep, robot, human, **options)

    return run


def results(outcome: EpisodeOutcome, agent: str) -> list[str]:
    """The result texts of one agent's actions, in order."""
    return [a.result for a in outcome.actions if a.agent == agent]


@pytest.fixture(scope="session")
def results_of() -> Callable[[EpisodeOutcome, str], list[str]]:
    return results
