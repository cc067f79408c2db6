"""The tiny house of tests/data, and episodes of it with an evaluation of a test's own."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cpartnr.scene.models import Scene, load_scene
from cpartnr.tasks.models import Episode, load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"
SCENE: Scene = load_scene(DATA / "tiny_scene.json")
EPISODES = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
BASE: dict[str, Any] = json.loads(EPISODES["tiny_move"].dump_line())
R, H = "agent_0", "agent_1"


def make_episode(props: list[dict[str, Any]], deps: Any = (), cons: Any = ()) -> Episode:
    """``tiny_move`` with these propositions, dependencies and constraints."""
    data = dict(BASE)
    data["evaluation"] = {
        "propositions": props,
        "dependencies": list(deps),
        "constraints": list(cons),
    }
    return Episode.model_validate(data)
