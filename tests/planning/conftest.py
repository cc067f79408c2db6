"""Shared fixtures of the oracle's tests: the tiny house, its catalogue, the domain."""

from __future__ import annotations

from pathlib import Path

import pytest

from cpartnr.planning import DomainModel, load_domain
from cpartnr.tasks.models import Episode, load_episodes

HERE = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def catalogue() -> dict[str, Episode]:
    """Handmade episodes of the tiny house, by id (see catalogue.jsonl)."""
    return {e.episode_id: e for e in load_episodes(HERE / "catalogue.jsonl")}


@pytest.fixture(scope="session")
def domain() -> DomainModel:
    return load_domain()
