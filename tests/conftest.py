"""Fixtures every test area shares: the handmade tiny house of tests/data, a private cache.

Under pytest-xdist (``make test`` runs ``pytest -n auto --dist loadfile``) each worker is
its own process with its own temporary folders, caches and session fixtures; a test file
runs whole on one worker, so a module's heavy fixture (a Ray instance, a real run, a
browser) starts once. The files with a ``slow`` or ``integration`` test go first, so the
longest ones do not start last and leave one worker running alone at the end.
"""

from __future__ import annotations

import os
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


LONG_MARKS = ("slow", "integration")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """On an xdist worker: files with a slow or integration test first, else in file order.

    The order of files is kept among the long ones and among the others, and a file's
    tests keep theirs; a run without xdist is left in plain file order.
    """
    if "PYTEST_XDIST_WORKER" not in os.environ:
        return
    long_files = {
        item.path for item in items if any(item.get_closest_marker(m) for m in LONG_MARKS)
    }
    items.sort(key=lambda item: item.path not in long_files)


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
