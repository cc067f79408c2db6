"""``cpartnr play --save-events DIR``: one played episode written as a run directory.

The layout is a run's (``run.json``, ``results.jsonl``, ``episodes/<condition>/<id>.jsonl``)
plus ``dataset/`` with the scene and the episode played, so that ``cpartnr view DIR``
shows it anywhere, whatever files it was played from.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import InputFileError
from cpartnr.io import write_atomic
from cpartnr.sim.events import EVENTS_VERSION

if TYPE_CHECKING:
    from cpartnr.scene.models import Scene
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode


def _record(outcome: EpisodeOutcome, episode: Episode, run_id: str) -> str:
    from cpartnr.runner.records import ResultRecord

    record = ResultRecord.of_episode(
        outcome.metrics,
        usage=(),
        wall_s=0.0,
        run_id=run_id,
        episode_id=episode.episode_id,
        scene_id=episode.scene_id,
        condition=outcome.condition,
        agents="script",
        categories=list(episode.categories),
        status="ok" if outcome.error is None else "error",
        error=outcome.error,
    )
    return record.model_dump_json()


def write_play_dir(
    root: Path, scene: Scene, episode: Episode, config: SimConfig, outcome: EpisodeOutcome
) -> Path:
    """Write the run directory of one played episode (files already there are replaced)."""
    from cpartnr.runner.rundir import jsonable, save_dataset

    meta: dict[str, object] = {
        "run_id": root.name,
        "config": {
            "split": "dataset",
            "conditions": [config.condition],
            "agents": {"label": "script"},
            "sim": jsonable(config.model_dump(exclude={"condition"})),
        },
        "command": ["cpartnr", "play"],
        "events_version": EVENTS_VERSION,
    }
    try:
        (root / "episodes" / config.condition).mkdir(parents=True, exist_ok=True)
        write_atomic(root / "run.json", json.dumps(meta, indent=2) + "\n")
        line = _record(outcome, episode, root.name)
        write_atomic(root / "results.jsonl", line + "\n")
        outcome.events.write_jsonl(
            root / "episodes" / config.condition / f"{episode.episode_id}.jsonl"
        )
    except OSError as exc:
        raise InputFileError(root, "", f"cannot be written ({exc.strerror})") from None
    save_dataset(root, [scene], [episode])
    return root
