"""The (scene, episode) pairs an oracle command solves: a dataset, or a scene and its episodes.

A dataset is loaded with the semantic checks of ``tasks verify`` (docs/safety.md); a scene
file with its episodes gets the strict models only (safe ids, finite numbers, bounded
counts), since a planning catalogue holds episodes verify refuses on purpose (one whose
goal already holds at the start).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cpartnr.scene.models import Scene
    from cpartnr.tasks.models import Episode

Pair = tuple["Scene", "Episode"]
"""An episode with its house."""


def load_pairs(
    dataset: str | None, scene: Path | None, episodes: Path | None, ids: Sequence[str] = ()
) -> tuple[list[Pair], str]:
    """The (scene, episode) pairs to solve, and the checksum of where they come from.

    Either a split name or dataset folder, or a scene file with an episodes file; ``ids``
    keeps only those episodes (in the data's order).

    Raises:
        CpartnrError: neither or both ways given.
        UnknownNameError: an id that is not among the episodes.
        InputFileError: an unreadable file, or an episode of another scene.
    """
    from cpartnr.errors import CpartnrError, UnknownNameError

    if (dataset is None) == (scene is None or episodes is None):
        raise CpartnrError("give a dataset, or both --scene and --episodes (not both ways)")
    if dataset is not None:
        from cpartnr.tasks.dataset import dataset_checksum, load_dataset

        ds = load_dataset(dataset)
        pairs = [(ds.scene_of(e), e) for e in ds.episodes]
        checksum = dataset_checksum(ds.path)
    else:
        assert scene is not None and episodes is not None
        pairs, checksum = _file_pairs(scene, episodes)
    if ids:
        known = {e.episode_id for _, e in pairs}
        missing = [i for i in ids if i not in known]
        if missing:
            raise UnknownNameError(f"no episode {missing[0]!r} among the given episodes")
        wanted = set(ids)
        pairs = [(s, e) for s, e in pairs if e.episode_id in wanted]
    return pairs, checksum


def _file_pairs(scene_path: Path, episodes_path: Path) -> tuple[list[Pair], str]:
    import hashlib

    from cpartnr.errors import InputFileError
    from cpartnr.scene.models import load_scene
    from cpartnr.tasks.dataset import load_episode_lines

    scene = load_scene(scene_path)
    lines = load_episode_lines(episodes_path)
    for line, e in lines:
        if e.scene_id != scene.scene_id:
            reason = f"scene {e.scene_id!r} is not the given scene {scene.scene_id!r}"
            raise InputFileError(episodes_path, f"episode {line}", reason)
    digest = hashlib.sha256(scene_path.read_bytes() + episodes_path.read_bytes()).hexdigest()
    return [(scene, e) for _, e in lines], digest
