"""What the viewer reads: a run directory and the dataset its episodes come from.

A run directory holds ``run.json``, ``results.jsonl`` and the event logs
``episodes/<condition>/<episode_id>.jsonl``. The houses and tasks are found, in order: in
the run directory's own ``dataset/`` folder (a sweep that saves its event logs, and
``cpartnr play --save-events DIR``, copy the scenes and episodes there), in the folder
given with ``--dataset``, or from the ``split`` that ``run.json`` names (a split shipped
with cpartnr, such as ``val``, or a dataset folder). The views written embed everything
they show, so they open anywhere.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from cpartnr.errors import CpartnrError, InputFileError, UnknownNameError
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.rundir import DATASET_DIR, EVENTS_DIR, RESULTS_FILE, RUN_FILE
from cpartnr.scene.models import Scene
from cpartnr.sim.events import Event
from cpartnr.tasks.models import Episode

ORACLE = "oracle"


@dataclass
class RunSource:
    """An open run directory, with its dataset found lazily."""

    root: Path
    dataset_override: Path | None = None

    @classmethod
    def open(cls, root: Path | str, dataset: Path | str | None = None) -> RunSource:
        """Check that ``root`` is a run directory.

        Raises:
            InputFileError: it is not a folder, or holds neither results nor event logs.
        """
        path = Path(root)
        if not path.is_dir():
            raise InputFileError(path, "", "no such run directory")
        if not (path / RESULTS_FILE).is_file() and not (path / EVENTS_DIR).is_dir():
            raise InputFileError(path, "", "holds no results.jsonl and no episodes/ folder")
        return cls(path, None if dataset is None else Path(dataset))

    @cached_property
    def meta(self) -> dict[str, object]:
        """``run.json`` (empty when there is none)."""
        path = self.root / RUN_FILE
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputFileError(path, "", f"cannot be read ({exc.__class__.__name__})") from None
        return data if isinstance(data, dict) else {}

    @property
    def config(self) -> dict[str, object]:
        """The run's configuration (``run.json``'s ``config``)."""
        config = self.meta.get("config")
        return config if isinstance(config, dict) else {}

    @cached_property
    def results(self) -> list[ResultRecord]:
        """Every ``results.jsonl`` line (a repeated key keeps its last line)."""
        from cpartnr.io import iter_jsonl_models, torn_notice

        path = self.root / RESULTS_FILE
        if not path.is_file():
            return []
        # A cut-off last line (a kill mid-write) is left out, and said so in one line.
        rows = {r.key: r for r in iter_jsonl_models(ResultRecord, path, torn_notice(path))}
        return list(rows.values())

    def events_path(self, condition: str, episode_id: str) -> Path:
        """The event log of one episode under one condition."""
        return self.root / EVENTS_DIR / condition / f"{episode_id}.jsonl"

    def logged(self) -> dict[str, list[str]]:
        """Episode id -> the conditions with an event log, in directory order."""
        out: dict[str, list[str]] = {}
        folder = self.root / EVENTS_DIR
        if not folder.is_dir():
            return out
        for cond in sorted(d for d in folder.iterdir() if d.is_dir()):
            for log in sorted(cond.glob("*.jsonl")):
                out.setdefault(log.stem, []).append(cond.name)
        return out

    def events(self, condition: str, episode_id: str) -> list[Event]:
        """One event log, read (and validated) by the engine's event models."""
        from cpartnr.sim.events import EventLog

        path = self.events_path(condition, episode_id)
        if not path.is_file():
            have = self.logged().get(episode_id, [])
            hint = f"; logged conditions: {', '.join(have)}" if have else ""
            raise UnknownNameError(
                f"no event log of episode {episode_id!r} under {condition!r} in {self.root}{hint}"
            )
        return list(EventLog.read_jsonl(path))

    # --- the dataset ------------------------------------------------------------------------

    @cached_property
    def dataset_path(self) -> Path:
        """The folder holding ``scenes/`` and ``episodes.jsonl`` for this run."""
        from cpartnr.tasks.dataset import resolve

        if self.dataset_override is not None:
            return resolve(self.dataset_override)
        own = self.root / DATASET_DIR
        if own.is_dir():
            return own
        split = self.config.get("split")
        if not isinstance(split, str):
            raise CpartnrError(
                f"{self.root} names no dataset (run.json has no split); give --dataset FOLDER"
            )
        try:
            return resolve(split)
        except InputFileError:
            raise CpartnrError(
                f"the dataset {split!r} of {self.root} is not here; give --dataset FOLDER"
            ) from None

    @cached_property
    def _episodes(self) -> dict[str, Episode]:
        from cpartnr.tasks.models import load_episodes

        return {e.episode_id: e for e in load_episodes(self.dataset_path / "episodes.jsonl")}

    def episode(self, episode_id: str) -> Episode:
        """The task of one episode.

        Raises:
            UnknownNameError: the dataset has no such episode.
        """
        found = self._episodes.get(episode_id)
        if found is None:
            raise UnknownNameError(f"no episode {episode_id!r} in {self.dataset_path}")
        return found

    def scene(self, scene_id: str) -> Scene:
        """The house an episode plays in."""
        from cpartnr.scene.models import load_scene

        path = self.dataset_path / "scenes" / f"{scene_id}.json"
        if path.is_file():
            scene = load_scene(path)
            if scene.scene_id == scene_id:
                return scene
        for file in sorted((self.dataset_path / "scenes").glob("*.json")):
            scene = load_scene(file)
            if scene.scene_id == scene_id:
                return scene
        raise UnknownNameError(f"no scene {scene_id!r} in {self.dataset_path / 'scenes'}")
