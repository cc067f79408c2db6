"""Fixtures every test area shares: the handmade tiny house of tests/data, a private cache."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from cpartnr.paths import CACHE_ENV
from cpartnr.scene.models import Scene, load_scene
from cpartnr.tasks.models import Episode, load_episodes

DATA = Path(__file__).resolve().parent / "data"

# No per-example deadline: tests check behaviour, benchmarks measure time (a loaded
# machine made a property test's first example miss hypothesis's default 200 ms).
settings.register_profile("cpartnr", deadline=None)
settings.load_profile("cpartnr")


@pytest.fixture(scope="session")
def _oracle_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("oracle-cache")


@pytest.fixture(autouse=True)
def private_cache(
    tmp_path_factory: pytest.TempPathFactory, _oracle_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> Path:
    """``$CPARTNR_CACHE_DIR`` of each test: its own LLM response cache, the session's plans.

    Sweeps keep LLM answers in the user's cache by default; a test must neither read
    another test's answers (fake servers answer the same prompts differently) nor write
    into the user's own cache. Oracle plans depend only on the episode, so the session's
    tests share one folder of them (a symbolic link). ``$XDG_CACHE_HOME`` stays as it is
    (other tools keep their caches there: matplotlib builds its font list once).
    """
    root = tmp_path_factory.mktemp("cache")
    (root / "oracle").symlink_to(_oracle_cache, target_is_directory=True)
    monkeypatch.setenv(CACHE_ENV, str(root))
    return root


@pytest.fixture(scope="session")
def tiny_scene() -> Scene:
    """The four-room house of ``tests/data/tiny_scene.json``."""
    return load_scene(DATA / "tiny_scene.json")


@pytest.fixture(scope="session")
def tiny_episodes() -> dict[str, Episode]:
    """Its six handmade episodes, by id."""
    return {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
