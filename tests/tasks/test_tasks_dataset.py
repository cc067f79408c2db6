"""Datasets: loading, checksums, and every semantic check of ``verify_dataset``."""

from __future__ import annotations

import copy
import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from cpartnr.errors import InputFileError, UnknownNameError
from cpartnr.paths import split_dir
from cpartnr.runner.oracle import solvability_check
from cpartnr.scene.models import Scene
from cpartnr.tasks.dataset import (
    CHECKSUM_FILE,
    compute_checksums,
    dataset_checksum,
    dataset_stats,
    load_dataset,
    verify_checksums,
    verify_dataset,
    write_checksums,
)
from cpartnr.tasks.models import Episode

DATA = Path(__file__).resolve().parents[1] / "data"

# A hand-written house and episode in exactly the format of schemas.md.
SCENE_TEXT = """{
  "scene_id": "house_03",
  "rooms": [
    {"id": "kitchen_1", "type": "kitchen", "x": 0.0, "y": 0.0, "width": 5.0, "depth": 4.0},
    {"id": "living_room_1", "type": "living_room", "x": 5.0, "y": 0.0, "width": 5.0, "depth": 4.0}
  ],
  "doors": [{"rooms": ["kitchen_1", "living_room_1"], "x": 5.0, "y": 2.0}],
  "furniture": [
    {"id": "counter_22", "type": "counter", "room": "kitchen_1", "x": 1.0, "y": 0.5,
     "supports": ["on"], "articulated": false, "has_faucet": false},
    {"id": "cabinet_5", "type": "cabinet", "room": "kitchen_1", "x": 4.0, "y": 0.5,
     "supports": ["on", "within"], "articulated": true, "has_faucet": false},
    {"id": "sink_3", "type": "sink", "room": "kitchen_1", "x": 2.5, "y": 0.5,
     "supports": ["on"], "articulated": false, "has_faucet": true},
    {"id": "table_7", "type": "table", "room": "living_room_1", "x": 7.5, "y": 2.0,
     "supports": ["on"], "articulated": false, "has_faucet": false}
  ]
}
"""
EPISODE: dict[str, Any] = {
    "episode_id": "val_0042",
    "scene_id": "house_03",
    "instruction": "Move the cup to the living room table, then wash it.",
    "objects": [
        {
            "id": "cup_0",
            "type": "cup",
            "on": "counter_22",
            "states": {"is_clean": False, "is_filled": False},
        },
        {"id": "plate_1", "type": "plate", "on": "counter_22", "states": {"is_clean": True}},
        {"id": "book_2", "type": "book", "within": "cabinet_5", "states": {}},
    ],
    "next_to": [["cup_0", "plate_1"]],
    "open": {"cabinet_5": False},
    "agents": {"agent_0": {"x": 2.0, "y": 2.0}, "agent_1": {"x": 8.0, "y": 3.0}},
    "evaluation": {
        "propositions": [
            {
                "function": "is_on_top",
                "args": {"object_handles": ["cup_0"], "receptacle_handles": ["table_7"]},
            },
            {"function": "is_clean", "args": {"object_handles": ["cup_0"]}},
        ],
        "dependencies": [],
        "constraints": [
            {"type": "TemporalConstraint", "args": {"dag_edges": [[0, 1]]}},
            {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": [0, 1]}},
        ],
    },
}


def write_dataset(root: Path, episodes: list[dict[str, Any]], scene_text: str = SCENE_TEXT) -> Path:
    (root / "scenes").mkdir(parents=True, exist_ok=True)
    (root / "scenes" / "house_03.json").write_text(scene_text)
    (root / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    return root


def test_a_hand_written_dataset_loads_and_verifies(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, [EPISODE])
    dataset = load_dataset(root)
    assert list(dataset.scenes) == ["house_03"]
    episode = dataset.episode("val_0042")
    assert episode.categories == ("temporal", "heterogeneous")
    assert dataset.scene_of(episode).scene_id == "house_03"
    assert verify_dataset(root) == []
    with pytest.raises(UnknownNameError):
        dataset.episode("val_9999")


def test_the_shared_tiny_house_verifies(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    shutil.copy(DATA / "tiny_scene.json", tmp_path / "scenes" / "tiny_house.json")
    shutil.copy(DATA / "tiny_episodes.jsonl", tmp_path / "episodes.jsonl")
    assert verify_dataset(tmp_path) == []


def test_the_committed_val_split_verifies() -> None:
    assert verify_dataset("val") == []
    assert verify_dataset(split_dir("val")) == []


def _set(path: str, value: Any) -> Any:
    def edit(episode: dict[str, Any]) -> None:
        *keys, last = path.split(".")
        node: Any = episode
        for key in keys:
            node = node[int(key)] if key.isdigit() else node[key]
        node[int(last) if last.isdigit() else last] = value

    return edit


PROP0 = "evaluation.propositions.0"
BROKEN = [
    (_set("objects.0.on", "shelf_9"), "unknown furniture 'shelf_9'"),
    (_set("objects.2.within", "counter_22"), "counter_22 does not support 'within'"),
    (_set(f"{PROP0}.args.object_handles", ["mug_9"]), "unknown object 'mug_9'"),
    (_set(f"{PROP0}.args.receptacle_handles", ["bed_1"]), "unknown furniture 'bed_1'"),
    (_set(f"{PROP0}.function", "is_inside"), "table_7 does not support 'within'"),
    (_set(f"{PROP0}.args.receptacle_handles", ["counter_22"]), "already holds at the start"),
    (_set(f"{PROP0}.args.number", 2), "number 2 exceeds its 1 handles"),
    (
        _set("evaluation.propositions.1.args.object_handles", ["book_2"]),
        "book_2 does not afford is_clean",
    ),
    (_set("evaluation.propositions.1.function", "is_dirty"), "no skill can achieve is_dirty"),
    (_set("objects.0.states.is_clean", True), "heterogeneous task needs no human-only skill"),
    (_set("next_to", [["cup_0", "book_2"]]), "cup_0 and book_2 do not stand on one furniture"),
    (_set("open", {"table_7": True}), "open.table_7: not an articulated furniture"),
    (_set("agents.agent_1", {"x": 50.0, "y": 3.0}), "agents.agent_1: (50.0, 3.0) lies in no room"),
    (_set("scene_id", "house_99"), "unknown scene 'house_99'"),
    (
        _set(
            "evaluation.propositions",
            [
                {
                    "function": "is_in_room",
                    "args": {"object_handles": ["cup_0"], "room_ids": ["attic_1"]},
                },
                {"function": "is_clean", "args": {"object_handles": ["cup_0"]}},
            ],
        ),
        "unknown room 'attic_1'",
    ),
    (
        _set(
            "evaluation.constraints",
            [
                {
                    "type": "SameArgConstraint",
                    "args": {"proposition_indices": [0, 1], "arg_names": ["room_ids"]},
                }
            ],
        ),
        "is_on_top has no argument 'room_ids'",
    ),
]


@pytest.mark.parametrize(("edit", "expected"), BROKEN, ids=[b[1][:30] for b in BROKEN])
def test_every_kind_of_problem_is_reported_on_one_line(
    tmp_path: Path, edit: Any, expected: str
) -> None:
    episode = copy.deepcopy(EPISODE)
    edit(episode)
    problems = verify_dataset(
        write_dataset(tmp_path, [EPISODE, {**episode, "episode_id": "val_0043"}])
    )
    assert len(problems) >= 1 and all("\n" not in p for p in problems)
    assert any(expected in p and "line 2 (val_0043)" in p for p in problems), problems
    assert not any("val_0042" in p for p in problems)


def test_schema_errors_and_broken_lines_do_not_stop_the_check(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, [EPISODE, {**EPISODE, "episode_id": "val_0042"}])
    with (root / "episodes.jsonl").open("a") as fh:
        fh.write("{not json\n")
        fh.write(json.dumps({**EPISODE, "episode_id": "val_0050", "surprise": 1}) + "\n")
    problems = verify_dataset(root)
    assert any("line 2 (val_0042): episode_id: used twice" in p for p in problems)
    assert any("line 3: not valid JSON" in p for p in problems)
    assert any("line 4.surprise: unknown field" in p for p in problems)


def test_a_broken_scene_file_is_a_problem(tmp_path: Path) -> None:
    root = write_dataset(
        tmp_path, [EPISODE], scene_text=SCENE_TEXT.replace('"x": 7.5', '"x": 70.5')
    )
    problems = verify_dataset(root)
    assert any("house_03.json: furniture.3" in p and "outside room" in p for p in problems)


def test_a_missing_folder_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputFileError):
        verify_dataset(tmp_path / "nowhere")


# --- checksums ----------------------------------------------------------------------------


def test_checksums_catch_changed_added_and_missing_files(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, [EPISODE])
    written = write_checksums(root)
    lines = written.read_text().splitlines()
    assert [re.fullmatch(r"[0-9a-f]{64}  \S+", line) is not None for line in lines] == [True, True]
    assert [line.split("  ")[1] for line in lines] == ["episodes.jsonl", "scenes/house_03.json"]
    assert verify_checksums(root) == [] and verify_dataset(root) == []
    before = dataset_checksum(root)
    (root / "episodes.jsonl").write_text((root / "episodes.jsonl").read_text() + "\n")
    (root / "scenes" / "extra.txt").write_text("x")
    problems = verify_checksums(root)
    assert any("episodes.jsonl: sha256 differs" in p for p in problems)
    assert any("scenes/extra.txt: not listed" in p for p in problems)
    assert dataset_checksum(root) != before
    (root / "scenes" / "extra.txt").unlink()
    (root / "episodes.jsonl").unlink()
    assert any("episodes.jsonl: listed but missing" in p for p in verify_checksums(root))


def test_a_malformed_checksum_file_is_reported(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, [EPISODE])
    (root / CHECKSUM_FILE).write_text("abc episodes.jsonl\n")
    assert verify_checksums(root) == [
        f"{root / CHECKSUM_FILE}: line 1: not a '<sha256>  <path>' line"
    ]


def test_compute_checksums_skips_the_checksum_file_and_hidden_files(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, [EPISODE])
    (root / ".DS_Store").write_text("x")
    write_checksums(root)
    assert sorted(compute_checksums(root)) == ["episodes.jsonl", "scenes/house_03.json"]


# --- a solvability check ------------------------------------------------------------------


def test_a_solvability_check_reports_what_it_rejects(tmp_path: Path) -> None:
    def check(scene: Scene, episode: Episode) -> str | None:
        return "UNSOLVABLE" if episode.episode_id == "val_0043" else None

    root = write_dataset(tmp_path, [EPISODE, {**EPISODE, "episode_id": "val_0043"}])
    assert verify_dataset(root) == []
    problems = verify_dataset(root, check)
    assert len(problems) == 1 and "val_0043" in problems[0] and "UNSOLVABLE" in problems[0]


# --- stats ---------------------------------------------------------------------------------


def test_stats_count_categories_rooms_and_objects(tmp_path: Path) -> None:
    second = {
        **EPISODE,
        "episode_id": "val_0043",
        "evaluation": {**EPISODE["evaluation"], "constraints": []},
    }
    second["evaluation"]["propositions"] = EPISODE["evaluation"]["propositions"][:1]
    stats = dataset_stats(load_dataset(write_dataset(tmp_path, [EPISODE, second])))
    assert stats["scenes"] == 1 and stats["episodes"] == 2
    assert stats["categories"] == {
        "constraint_free": 1,
        "spatial": 0,
        "temporal": 1,
        "heterogeneous": 1,
    }
    assert stats["shares"] == {
        "constraint_free": 0.5,
        "spatial": 0.0,
        "temporal": 0.5,
        "heterogeneous": 0.5,
    }
    assert stats["rooms"] == {
        "per_scene": {"min": 2, "max": 2, "mean": 2.0},
        "by_type": {"kitchen": 1, "living_room": 1},
    }
    assert stats["objects"]["per_episode"] == {"min": 3, "max": 3, "mean": 3.0}  # type: ignore[index]


def test_the_real_oracle_solves_sample_val_episodes(tmp_path: Path) -> None:
    dataset = load_dataset("val")
    wanted = ("constraint_free", "spatial", "temporal", "heterogeneous")
    sample = [next(e for e in dataset.episodes if e.categories == (c,)) for c in wanted]
    (tmp_path / "scenes").mkdir()
    for scene_id in sorted({e.scene_id for e in sample}):
        shutil.copy(dataset.path / "scenes" / f"{scene_id}.json", tmp_path / "scenes")
    (tmp_path / "episodes.jsonl").write_text("".join(e.dump_line() + "\n" for e in sample))
    assert verify_dataset(tmp_path, solvability_check()) == []
