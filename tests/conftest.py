"""Fixtures every test area shares: the handmade tiny house of tests/data."""

from __future__ import annotations

from pathlib import Path

import pytest

from cpartnr.scene.models import Scene, load_scene
from cpartnr.tasks.models import Episode, load_episodes

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def tiny_scene() -> Scene:
    """The four-room house of ``tests/data/tiny_scene.json``."""
    return load_scene(DATA / "tiny_scene.json")


@pytest.fixture(scope="session")
def tiny_episodes() -> dict[str, Episode]:
    """Its six handmade episodes, by id."""
    return {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
