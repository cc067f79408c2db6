"""Datasets on disk: load a split, checksum its files, verify every episode.

A dataset folder holds ``scenes/<scene_id>.json``, ``episodes.jsonl`` and, for a
committed split, ``CHECKSUM`` (``sha256sum`` format: one ``<hex>  <relative path>`` line
per file, sorted by path). :func:`verify_dataset` returns every problem as one line:
schema errors, semantic errors (a handle that does not exist, a relation the furniture
does not support, a proposition that already holds at the start, a state the object does
not afford, a heterogeneous task that needs no human-only skill), checksum mismatches,
and, given a solvability check, every episode it rejects (the commands pass the PDDL
oracle's; this layer knows nothing of planning).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cpartnr.errors import InputFileError, UnknownNameError
from cpartnr.io import validate
from cpartnr.scene.models import Scene, load_scene
from cpartnr.tasks.models import (
    STATE_FUNCTIONS,
    DifferentArgConstraint,
    Episode,
    InRoom,
    Inside,
    NextTo,
    OnTop,
    SameArgConstraint,
    StateProp,
)

CHECKSUM_FILE = "CHECKSUM"
EPISODES_FILE = "episodes.jsonl"
SCENES_DIR = "scenes"
ACHIEVABLE_STATES = ("is_clean", "is_filled", "is_powered_on", "is_powered_off")
"""State propositions some (human-only) skill can make true; none makes a thing dirty or empty."""


@dataclass(frozen=True)
class Dataset:
    """A loaded dataset: its folder, scenes by id, episodes in file order."""

    path: Path
    scenes: dict[str, Scene]
    episodes: list[Episode]

    def episode(self, episode_id: str) -> Episode:
        """The episode with this id.

        Raises:
            UnknownNameError: if there is none.
        """
        for episode in self.episodes:
            if episode.episode_id == episode_id:
                return episode
        raise UnknownNameError(f"no episode {episode_id!r} in {self.path}")

    def scene_of(self, episode: Episode) -> Scene:
        """The scene an episode plays in."""
        try:
            return self.scenes[episode.scene_id]
        except KeyError:
            raise InputFileError(
                self.path / EPISODES_FILE, episode.episode_id, f"unknown scene {episode.scene_id!r}"
            ) from None


def resolve(split_or_path: str | Path) -> Path:
    """A dataset folder from a split name (``val``) or a path.

    Raises:
        InputFileError: if it names no folder.
    """
    from cpartnr.paths import split_dir

    path = Path(split_or_path)
    if path.is_dir():
        return path
    if "/" not in str(split_or_path) and split_dir(str(split_or_path)).is_dir():
        return split_dir(str(split_or_path))
    raise InputFileError(path, "", "no such dataset folder (give a split name or a folder)")


def load_dataset(split_or_path: str | Path, *, check: bool = True) -> Dataset:
    """Load and validate every scene and episode of a dataset folder.

    With ``check`` (the default: what ``run``, ``play``, the API and the env load), the
    episodes also pass the semantic checks of ``tasks verify`` (:func:`check_episodes`),
    once per content: a folder whose files were checked before in this process is not
    checked again.

    Raises:
        InputFileError: the first problem, naming the file, the line and the field.
    """
    path = resolve(split_or_path)
    scenes = {}
    digest = hashlib.sha256()
    for file in sorted((path / SCENES_DIR).glob("*.json")):
        scene = load_scene(file)
        if scene.scene_id != file.stem:
            reason = f"{scene.scene_id!r} differs from the file name"
            raise InputFileError(file, "scene_id", reason)
        scenes[scene.scene_id] = scene
        digest.update(file.name.encode() + b"\0" + file.read_bytes() + b"\0")
    file = path / EPISODES_FILE
    lines = load_episode_lines(file)
    if check:
        digest.update(file.read_bytes())
        check_episodes(scenes, lines, file, key=digest.hexdigest())
    return Dataset(path, scenes, [e for _, e in lines])


def load_episode_lines(path: Path | str) -> list[tuple[int, Episode]]:
    """Every episode of a JSONL file with its line number, validated (no semantic checks)."""
    from cpartnr.io import iter_json_lines

    return [
        (n, validate(Episode, data, path, prefix=f"line {n}")) for n, data in iter_json_lines(path)
    ]


_CHECKED: set[str] = set()
"""Content hashes of the datasets (or scene and episode files) checked in this process."""


def check_episodes(
    scenes: dict[str, Scene],
    lines: list[tuple[int, Episode]],
    file: Path | str,
    *,
    key: str | None = None,
) -> None:
    """The semantic checks of ``tasks verify`` on loaded episodes; the first problem raised.

    Ids used twice, a scene that is not there, and every :func:`episode_problems` line.
    ``key`` (a hash of the files' contents) skips a check already passed in this process.

    Raises:
        InputFileError: naming the file, the line, the episode and the problem.
    """
    if key is not None and key in _CHECKED:
        return
    seen: set[str] = set()
    for n, episode in lines:
        where = f"line {n} ({episode.episode_id})"
        if episode.episode_id in seen:
            raise InputFileError(file, where, "episode_id: used twice")
        seen.add(episode.episode_id)
        scene = scenes.get(episode.scene_id)
        if scene is None:
            raise InputFileError(file, where, f"scene_id: unknown scene {episode.scene_id!r}")
        found = episode_problems(scene, episode)
        if found:
            raise InputFileError(file, where, found[0])
    if key is not None:
        _CHECKED.add(key)


def check_episode(scene: Scene, episode: Episode, file: Path | str, line: int) -> None:
    """:func:`check_episodes` of one episode in its scene (``play`` and the oracle's files)."""
    digest = hashlib.sha256(scene.model_dump_json().encode() + b"\0" + episode.dump_line().encode())
    check_episodes({scene.scene_id: scene}, [(line, episode)], file, key=digest.hexdigest())


# --- checksums ------------------------------------------------------------------------


def compute_checksums(path: Path) -> dict[str, str]:
    """sha256 of every file under ``path`` but CHECKSUM and hidden ones, by relative path."""
    out = {}
    for file in sorted(path.rglob("*")):
        rel = file.relative_to(path).as_posix()
        if (
            file.is_file()
            and rel != CHECKSUM_FILE
            and not any(p.startswith(".") for p in rel.split("/"))
        ):
            out[rel] = hashlib.sha256(file.read_bytes()).hexdigest()
    return dict(sorted(out.items()))


def checksum_text(sums: dict[str, str]) -> str:
    """The CHECKSUM file's text for these sums (``sha256sum -c`` reads it)."""
    return "".join(f"{digest}  {rel}\n" for rel, digest in sorted(sums.items()))


def write_checksums(path: Path) -> Path:
    """Write ``path/CHECKSUM`` for the files there now; return its path."""
    out = path / CHECKSUM_FILE
    out.write_text(checksum_text(compute_checksums(path)), encoding="utf-8", newline="\n")
    return out


def dataset_checksum(split_or_path: str | Path) -> str:
    """One sha256 for the whole dataset (over its files' sums), for run directories."""
    sums = compute_checksums(resolve(split_or_path))
    return hashlib.sha256(checksum_text(sums).encode()).hexdigest()


def verify_checksums(path: Path) -> list[str]:
    """Problems between ``path/CHECKSUM`` and the files (none if there is no CHECKSUM)."""
    file = path / CHECKSUM_FILE
    if not file.is_file():
        return []
    listed: dict[str, str] = {}
    for n, line in enumerate(file.read_text(encoding="utf-8").splitlines(), start=1):
        digest, sep, rel = line.partition("  ")
        if not sep or len(digest) != 64:
            return [f"{file}: line {n}: not a '<sha256>  <path>' line"]
        listed[rel] = digest
    actual = compute_checksums(path)
    problems = [f"{file}: {rel}: listed but missing" for rel in sorted(set(listed) - set(actual))]
    problems += [f"{file}: {rel}: not listed" for rel in sorted(set(actual) - set(listed))]
    problems += [
        f"{file}: {rel}: sha256 differs (file changed)"
        for rel in sorted(set(listed) & set(actual))
        if listed[rel] != actual[rel]
    ]
    return problems


# --- semantic checks ------------------------------------------------------------------


def _placement_problems(scene: Scene, episode: Episode) -> list[str]:
    out = []
    furniture = scene.furniture_by_id
    for k, obj in enumerate(episode.objects):
        f = furniture.get(obj.furniture)
        if f is None:
            out.append(f"objects.{k}.{obj.relation}: unknown furniture {obj.furniture!r}")
        elif obj.relation not in f.supports:
            out.append(f"objects.{k}.{obj.relation}: {f.id} does not support {obj.relation!r}")
    objects = episode.object_by_id
    for k, (a, b) in enumerate(episode.next_to):
        if objects[a].furniture != objects[b].furniture:
            out.append(f"next_to.{k}: {a} and {b} do not stand on one furniture")
    for fid in sorted(episode.open):
        if fid not in furniture or not furniture[fid].articulated:
            out.append(f"open.{fid}: not an articulated furniture of {scene.scene_id}")
    for agent, p in sorted(episode.agents.items()):
        if not any(r.contains(p.x, p.y) for r in scene.rooms):
            out.append(f"agents.{agent}: ({p.x}, {p.y}) lies in no room")
    return out


def _proposition_problems(scene: Scene, episode: Episode) -> list[str]:
    out = []
    objects = episode.object_by_id
    for i, prop in enumerate(episode.evaluation.propositions):
        where = f"evaluation.propositions.{i} ({prop.function})"
        if isinstance(prop, NextTo):
            handles = prop.args.entity_handles_a + prop.args.entity_handles_b
            counted = prop.args.entity_handles_a
        else:
            handles = counted = prop.args.object_handles
        out += [f"{where}: unknown object {h!r}" for h in handles if h not in objects]
        if prop.args.number > len(set(counted)):
            out.append(
                f"{where}: number {prop.args.number} exceeds its {len(set(counted))} handles"
            )
        if isinstance(prop, OnTop | Inside):
            relation = "on" if isinstance(prop, OnTop) else "within"
            for h in prop.args.receptacle_handles:
                f = scene.furniture_by_id.get(h)
                if f is None:
                    out.append(f"{where}: unknown furniture {h!r}")
                elif relation not in f.supports:
                    out.append(f"{where}: {h} does not support {relation!r}")
        if isinstance(prop, InRoom):
            out += [
                f"{where}: unknown room {r!r}"
                for r in prop.args.room_ids
                if r not in scene.room_by_id
            ]
        if isinstance(prop, StateProp):
            key = STATE_FUNCTIONS[prop.function][0]
            out += [
                f"{where}: {h} does not afford {key}"
                for h in prop.args.object_handles
                if h in objects and key not in objects[h].states
            ]
            if prop.function not in ACHIEVABLE_STATES:
                out.append(f"{where}: no skill can achieve {prop.function}")
    return out


def _constraint_problems(episode: Episode) -> list[str]:
    out = []
    props = episode.evaluation.propositions
    for k, con in enumerate(episode.evaluation.constraints):
        if not isinstance(con, SameArgConstraint | DifferentArgConstraint):
            continue
        for pos, i in enumerate(con.args.proposition_indices):
            arg = con.args.arg_for(pos)
            if arg not in type(props[i].args).model_fields:
                out.append(
                    f"evaluation.constraints.{k}: {props[i].function} has no argument {arg!r}"
                )
    return out


def _start_problems(scene: Scene, episode: Episode) -> list[str]:
    from cpartnr.tasks.evaluation import holds_initially

    props = episode.evaluation.propositions
    held = holds_initially(episode, scene)
    out = [
        f"evaluation.propositions.{i} ({props[i].function}): already holds at the start"
        for i in held
    ]
    if "heterogeneous" in episode.categories:
        needed = [
            i
            for i, p in enumerate(props)
            if isinstance(p, StateProp) and p.function in ACHIEVABLE_STATES and i not in held
        ]
        if not needed:
            out.append(
                "heterogeneous task needs no human-only skill"
                " (every state goal holds already or cannot be reached)"
            )
    return out


def episode_problems(scene: Scene, episode: Episode) -> list[str]:
    """Every semantic problem of one episode in its scene, as ``field: reason`` lines."""
    out = _placement_problems(scene, episode) + _proposition_problems(scene, episode)
    out += _constraint_problems(episode)
    if not out:  # the start state can only be built from valid handles
        out += _start_problems(scene, episode)
    return out


# --- the whole dataset ----------------------------------------------------------------


SolvableCheck = Callable[[Scene, Episode], str | None]
"""Solves an episode: None if solved, else why not (a status name)."""


def _scene_problems(path: Path) -> tuple[dict[str, Scene], list[str]]:
    scenes: dict[str, Scene] = {}
    problems = []
    files = sorted((path / SCENES_DIR).glob("*.json"))
    if not files:
        problems.append(f"{path / SCENES_DIR}: no scene files")
    for file in files:
        try:
            scene = load_scene(file)
        except InputFileError as exc:
            problems.append(str(exc))
            continue
        if scene.scene_id != file.stem:
            problems.append(f"{file}: scene_id: {scene.scene_id!r} differs from the file name")
        scenes[scene.scene_id] = scene
    return scenes, problems


def _episode_lines(file: Path) -> tuple[list[tuple[int, Episode]], list[str]]:
    from cpartnr.io import iter_text_lines, parse_json

    if not file.is_file():
        return [], [f"{file}: no such file"]
    episodes, problems = [], []
    try:
        for n, line in iter_text_lines(file):
            try:
                data = parse_json(line, file, f"line {n}")
                episodes.append((n, validate(Episode, data, file, prefix=f"line {n}")))
            except InputFileError as exc:
                problems.append(str(exc))
    except InputFileError as exc:  # a line that is not UTF-8: the rest cannot be read
        problems.append(str(exc))
    if not episodes and not problems:
        problems.append(f"{file}: no episodes")
    return episodes, problems


def verify_dataset(split_or_path: str | Path, check: SolvableCheck | None = None) -> list[str]:
    """Every problem of a dataset folder, one line each (empty: the dataset is sound).

    Args:
        split_or_path: a split name or a dataset folder.
        check: also solve every otherwise sound episode with it (the oracle's check).

    Raises:
        InputFileError: if the folder does not exist.
    """
    path = resolve(split_or_path)
    scenes, problems = _scene_problems(path)
    file = path / EPISODES_FILE
    episodes, episode_errors = _episode_lines(file)
    problems += episode_errors
    seen: set[str] = set()
    for n, episode in episodes:
        where = f"{file}: line {n} ({episode.episode_id})"
        if episode.episode_id in seen:
            problems.append(f"{where}: episode_id: used twice")
        seen.add(episode.episode_id)
        scene = scenes.get(episode.scene_id)
        if scene is None:
            problems.append(f"{where}: scene_id: unknown scene {episode.scene_id!r}")
            continue
        found = episode_problems(scene, episode)
        problems += [f"{where}: {p}" for p in found]
        if check is not None and not found:
            status = check(scene, episode)
            if status is not None:
                problems.append(f"{where}: the oracle finds no plan ({status})")
    return problems + verify_checksums(path)


def _spread(values: list[int]) -> dict[str, float]:
    if not values:
        return {"min": 0, "max": 0, "mean": 0.0}
    return {"min": min(values), "max": max(values), "mean": round(sum(values) / len(values), 2)}


def dataset_stats(dataset: Dataset) -> dict[str, object]:
    """Counts of a dataset: scenes, episodes, categories (counts and shares), rooms, objects."""
    from collections import Counter

    from cpartnr.tasks.models import CATEGORIES

    episodes = dataset.episodes
    n = len(episodes)
    per_category = Counter(c for e in episodes for c in e.categories)
    combos = Counter("+".join(e.categories) for e in episodes)
    scenes = list(dataset.scenes.values())
    return {
        "path": str(dataset.path),
        "scenes": len(scenes),
        "episodes": n,
        "categories": {c: per_category.get(c, 0) for c in CATEGORIES},
        "shares": {c: round(per_category.get(c, 0) / n, 4) if n else 0.0 for c in CATEGORIES},
        "category_combos": dict(sorted(combos.items())),
        "rooms": {
            "per_scene": _spread([len(s.rooms) for s in scenes]),
            "by_type": dict(sorted(Counter(r.type for s in scenes for r in s.rooms).items())),
        },
        "furniture": {"per_scene": _spread([len(s.furniture) for s in scenes])},
        "objects": {
            "per_episode": _spread([len(e.objects) for e in episodes]),
            "by_type": dict(sorted(Counter(o.type for e in episodes for o in e.objects).items())),
        },
        "propositions": {
            "per_episode": _spread([len(e.evaluation.propositions) for e in episodes]),
            "by_function": dict(
                sorted(
                    Counter(p.function for e in episodes for p in e.evaluation.propositions).items()
                )
            ),
        },
        "episodes_per_scene": dict(sorted(Counter(e.scene_id for e in episodes).items())),
    }
