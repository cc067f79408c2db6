"""The oracle's result cache: one JSON file per key in a folder (never pickle).

The key hashes only what changes the answer: the scene, the episode, the domain file,
the planner settings, the oracle's version tag (:data:`ORACLE_VERSION`), and the source
of the planning code itself (so a change to the
compiler cannot serve stale plans). Writes go through a temporary file and a rename, so
two worker processes never leave a half-written entry. The folder is the user's cache
folder, beside the LLM cache (:func:`default_cache_dir`), not the working directory.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Mapping
from functools import cache
from pathlib import Path

from cpartnr.paths import cache_home
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode

_CODE_FILES = (
    "cache.py",
    "compile.py",
    "domain.py",
    "engine.py",
    "formula.py",
    "goals.py",
    "planners.py",
    "searches.py",
    "solve.py",
    "steps.py",
)


ORACLE_VERSION = "2"
"""The oracle's result format and semantics; part of every key, so results of an older
oracle (other fields, other schedules, no bound) are never served."""


def default_cache_dir() -> Path:
    """``oracle/`` in :func:`cpartnr.paths.cache_home`, beside the LLM cache."""
    return cache_home() / "oracle"


@cache
def code_checksum() -> str:
    """sha256 over the planning modules that decide a result (read once per process)."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _CODE_FILES:
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def result_key(
    scene: Scene, episode: Episode, domain_text: str, settings: dict[str, object]
) -> str:
    """The cache key of one solve."""
    payload = {
        "scene": scene.model_dump(mode="json"),
        # The instruction is words for agents; the oracle reads the evaluation.
        "episode": episode.model_dump(mode="json", exclude={"instruction"}),
        "domain": hashlib.sha256(domain_text.encode()).hexdigest(),
        "settings": settings,
        "code": code_checksum(),
        "oracle": ORACLE_VERSION,
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class ResultCache:
    """A folder of ``<key>.json`` files."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, key: str) -> Path:
        """The file of a key."""
        return self.folder / f"{key}.json"

    def get(self, key: str) -> dict[str, object] | None:
        """The stored result, or None (a missing or unreadable entry is a miss)."""
        try:
            data = json.loads(self.path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def put(self, key: str, data: Mapping[str, object]) -> None:
        """Store a result atomically."""
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(data, fh, sort_keys=True)
            os.replace(tmp, self.path(key))
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
