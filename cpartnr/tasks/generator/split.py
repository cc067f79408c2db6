"""A whole split: houses, a category schedule, episodes, and the files they are written to.

Everything is drawn from ``random.Random`` instances seeded by strings such as
``"val:0:episode:42"`` (string seeds hash the same way on every machine and Python run),
one per house and one per episode, so an episode does not depend on any other and the
same command writes the same bytes.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cpartnr.scene.models import Scene
from cpartnr.tasks.generator.episodes import draw_episode
from cpartnr.tasks.generator.goals import SceneIndex
from cpartnr.tasks.generator.houses import MAX_ROOMS, MIN_ROOMS, generate_house
from cpartnr.tasks.models import Episode

DEFAULT_COUNT = 1000
DEFAULT_HOUSES = 12
COMBO_WEIGHTS: tuple[tuple[tuple[str, ...], int], ...] = (
    ((), 250),
    (("spatial",), 300),
    (("temporal",), 200),
    (("heterogeneous",), 170),
    (("spatial", "temporal"), 30),
    (("heterogeneous", "temporal"), 30),
    (("heterogeneous", "spatial"), 20),
)
"""Episodes per thousand for each category combo: 25% constraint-free, 35% spatial,
26% temporal, 22% heterogeneous (PARTNR's validation mix; a task may be in several)."""


@dataclass(frozen=True)
class GeneratedSplit:
    """The houses and episodes of one split, in file order."""

    split: str
    scenes: list[Scene]
    episodes: list[Episode]


def combo_schedule(rng: random.Random, count: int) -> list[tuple[str, ...]]:
    """``count`` combos in the weights' proportions (largest remainder), shuffled."""
    total = sum(w for _, w in COMBO_WEIGHTS)
    quotas = [count * w / total for _, w in COMBO_WEIGHTS]
    counts = [int(q) for q in quotas]
    order = sorted(range(len(quotas)), key=lambda i: (counts[i] - quotas[i], i))
    for i in order[: count - sum(counts)]:
        counts[i] += 1
    schedule = [
        combo for (combo, _), n in zip(COMBO_WEIGHTS, counts, strict=True) for _ in range(n)
    ]
    rng.shuffle(schedule)
    return schedule


def house_sizes(rng: random.Random, houses: int) -> list[int]:
    """Room counts: every size from 6 to 12 once (when there are enough houses), then random."""
    sizes = list(range(MIN_ROOMS, MAX_ROOMS + 1))[:houses]
    sizes += [rng.randint(MIN_ROOMS, MAX_ROOMS) for _ in range(houses - len(sizes))]
    rng.shuffle(sizes)
    return sizes


def scene_id(split: str, k: int) -> str:
    """``house_03`` in the val split, ``<split>_house_03`` in any other."""
    return f"house_{k:02d}" if split == "val" else f"{split}_house_{k:02d}"


def generate_split(
    split: str = "val",
    seed: int = 0,
    count: int = DEFAULT_COUNT,
    houses: int = DEFAULT_HOUSES,
    keep: Callable[[Scene, Episode], bool] | None = None,
    progress: Callable[[int], None] | None = None,
) -> GeneratedSplit:
    """Generate a split; ``keep`` may drop episodes (their ids are not reused).

    ``progress`` is called with the number of episodes drawn so far.

    Raises:
        ValueError: if ``count`` or ``houses`` is below 1.
    """
    if count < 1 or houses < 1:
        raise ValueError("count and houses must be at least 1")
    sizes = house_sizes(random.Random(f"{split}:{seed}:houses"), houses)
    scenes = [
        generate_house(random.Random(f"{split}:{seed}:house:{k}"), scene_id(split, k), n)
        for k, n in enumerate(sizes)
    ]
    indexes = [SceneIndex(s) for s in scenes]
    plan = random.Random(f"{split}:{seed}:schedule")
    combos = combo_schedule(plan, count)
    where = [i % houses for i in range(count)]
    plan.shuffle(where)
    episodes = []
    for i, (combo, k) in enumerate(zip(combos, where, strict=True)):
        rng = random.Random(f"{split}:{seed}:episode:{i}")
        episode = draw_episode(rng, scenes[k], combo, f"{split}_{i:04d}", indexes[k])
        if keep is None or keep(scenes[k], episode):
            episodes.append(episode)
        if progress is not None:
            progress(i + 1)
    return GeneratedSplit(split, scenes, episodes)


def scene_text(scene: Scene) -> str:
    """A scene file's exact text (pydantic's field order, two-space indent, final newline)."""
    return json.dumps(scene.model_dump(mode="json"), indent=2) + "\n"


def episode_line(episode: Episode) -> str:
    """An episodes.jsonl line's exact text (compact, absent ``on``/``within`` left out)."""
    return json.dumps(episode.model_dump(mode="json", exclude_none=True), separators=(",", ":"))


def write_split(generated: GeneratedSplit, out_dir: Path) -> list[Path]:
    """Write scenes/, episodes.jsonl and CHECKSUM under ``out_dir``; return the files written.

    Scene files of ``out_dir/scenes`` that this split does not contain are removed, so the
    folder and its checksum file describe exactly this split.
    """
    from cpartnr.tasks.dataset import write_checksums

    scenes_dir = out_dir / "scenes"
    scenes_dir.mkdir(parents=True, exist_ok=True)
    wanted = {f"{s.scene_id}.json" for s in generated.scenes}
    for stale in sorted(scenes_dir.glob("*.json")):
        if stale.name not in wanted:
            stale.unlink()
    written = []
    for scene in generated.scenes:
        path = scenes_dir / f"{scene.scene_id}.json"
        path.write_text(scene_text(scene), encoding="utf-8", newline="\n")
        written.append(path)
    episodes_path = out_dir / "episodes.jsonl"
    lines = "".join(episode_line(e) + "\n" for e in generated.episodes)
    episodes_path.write_text(lines, encoding="utf-8", newline="\n")
    written.append(episodes_path)
    written.append(write_checksums(out_dir))
    return written
