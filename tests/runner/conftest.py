"""Fixtures of the runner tests: small datasets in the split layout."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cpartnr.tasks.dataset import write_checksums

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="session")
def tiny_split(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shared tiny house and its six episodes, as a dataset folder."""
    root = tmp_path_factory.mktemp("tiny_split")
    (root / "scenes").mkdir()
    shutil.copy(DATA / "tiny_scene.json", root / "scenes" / "tiny_house.json")
    shutil.copy(DATA / "tiny_episodes.jsonl", root / "episodes.jsonl")
    write_checksums(root)
    return root


@pytest.fixture(scope="session")
def mini_split(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generated split of 60 episodes in two houses (every category)."""
    from cpartnr.tasks.generator.split import generate_split, write_split

    root = tmp_path_factory.mktemp("mini_split")
    write_split(generate_split("mini", seed=1, count=60, houses=2), root)
    return root
