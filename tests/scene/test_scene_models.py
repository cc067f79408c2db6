"""Scene files: a bad one gets one error naming the file, the field path and the reason."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cpartnr.errors import InputFileError
from cpartnr.io import load_json_model
from cpartnr.scene.models import Scene, load_scene

DATA = Path(__file__).resolve().parents[1] / "data"
TINY: dict[str, Any] = json.loads((DATA / "tiny_scene.json").read_text())
Mutation = Callable[[dict[str, Any]], None]


def write(tmp_path: Path, data: object, name: str = "scene.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def error_of(tmp_path: Path, mutate: Mutation) -> InputFileError:
    data = copy.deepcopy(TINY)
    mutate(data)
    path = write(tmp_path, data)
    with pytest.raises(InputFileError) as info:
        load_json_model(Scene, path)
    err = info.value
    assert str(path) in str(err) and err.field in str(err) and err.reason in str(err)
    assert "\n" not in str(err)
    return err


def test_the_tiny_scene_loads_with_implicit_floors() -> None:
    scene = load_scene(DATA / "tiny_scene.json")
    assert len(scene.all_furniture) == len(scene.furniture) + len(scene.rooms)
    assert scene.furniture_of_room["hallway_1"] == ("shelf_4", "floor_hallway_1")
    floor = scene.furniture_by_id["floor_bedroom_1"]
    assert floor.is_floor and floor.supports == ("on",) and (floor.x, floor.y) == (3.0, 7.5)
    assert scene.room_by_id["kitchen_1"].centre == (3.0, 2.5)


def door_off_the_wall(d: dict[str, Any]) -> None:
    d["doors"][0]["x"] = 5.0


def door_at_a_corner(d: dict[str, Any]) -> None:
    # bedroom_1 and hallway_1 touch only at the point (6, 5): a corner is not a wall.
    d["doors"].append({"rooms": ["bedroom_1", "hallway_1"], "x": 6.0, "y": 5.0})


def overlapping_rooms(d: dict[str, Any]) -> None:
    d["rooms"][1]["x"] = 5.0


def furniture_outside(d: dict[str, Any]) -> None:
    d["furniture"][2]["y"] = 6.0


def unknown_room(d: dict[str, Any]) -> None:
    d["furniture"][3]["room"] = "attic_1"


def duplicate_furniture(d: dict[str, Any]) -> None:
    d["furniture"][4]["id"] = "counter_0"


def duplicate_room(d: dict[str, Any]) -> None:
    d["rooms"][3]["id"] = "kitchen_1"


def explicit_floor(d: dict[str, Any]) -> None:
    d["furniture"][0]["id"] = "floor_kitchen_1"


def missing_field(d: dict[str, Any]) -> None:
    del d["rooms"][2]["depth"]


def unknown_field(d: dict[str, Any]) -> None:
    d["furniture"][1]["colour"] = "red"


def door_to_itself(d: dict[str, Any]) -> None:
    d["doors"][0]["rooms"] = ["kitchen_1", "kitchen_1"]


def door_to_nowhere(d: dict[str, Any]) -> None:
    d["doors"][1]["rooms"] = ["hallway_1", "garage_1"]


def unreachable_room(d: dict[str, Any]) -> None:
    del d["doors"][2]


def flat_room(d: dict[str, Any]) -> None:
    d["rooms"][0]["width"] = 0


def no_supports(d: dict[str, Any]) -> None:
    d["furniture"][0]["supports"] = []


def bad_relation(d: dict[str, Any]) -> None:
    d["furniture"][0]["supports"] = ["under"]


def wrong_type(d: dict[str, Any]) -> None:
    d["rooms"][0]["x"] = "left"


@pytest.mark.parametrize(
    ("mutate", "field", "reason"),
    [
        (door_off_the_wall, "doors.0", "is not on the wall"),
        (door_at_a_corner, "doors.3", "is not on the wall"),
        (overlapping_rooms, "rooms.1", "overlap"),
        (furniture_outside, "furniture.2", "lies outside room 'kitchen_1'"),
        (unknown_room, "furniture.3.room", "unknown room 'attic_1'"),
        (duplicate_furniture, "furniture.4.id", "'counter_0' is used twice"),
        (duplicate_room, "rooms.3.id", "'kitchen_1' is used twice"),
        (explicit_floor, "furniture.0.id", "'floor_kitchen_1' is used twice"),
        (missing_field, "rooms.2.depth", "field required"),
        (unknown_field, "furniture.1.colour", "unknown field"),
        (door_to_itself, "doors.0.rooms", "to itself"),
        (door_to_nowhere, "doors.1.rooms", "unknown room 'garage_1'"),
        (unreachable_room, "doors", "cannot be reached"),
        (flat_room, "rooms.0.width", "greater than 0"),
        (no_supports, "furniture.0.supports", "at least one"),
        (bad_relation, "furniture.0.supports.0", "'on' or 'within'"),
        (wrong_type, "rooms.0.x", "number"),
    ],
)
def test_bad_scene_names_file_field_and_reason(
    tmp_path: Path, mutate: Mutation, field: str, reason: str
) -> None:
    err = error_of(tmp_path, mutate)
    assert err.field == field
    assert reason in err.reason


def test_not_json(tmp_path: Path) -> None:
    path = write(tmp_path, '{"scene_id": "x",\n "rooms": [}')
    with pytest.raises(InputFileError) as info:
        load_scene(path)
    assert info.value.field == "line 2" and "not valid JSON" in info.value.reason
    assert str(info.value).startswith(f"{path}: line 2: not valid JSON")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such file"):
        load_scene(tmp_path / "nope.json")


def test_a_door_anywhere_on_a_shared_wall_is_fine(tmp_path: Path) -> None:
    data = copy.deepcopy(TINY)
    data["doors"][0]["y"] = 5.0  # the end of the kitchen/hallway wall
    scene = load_json_model(Scene, write(tmp_path, data))
    assert scene.doors[0].y == 5.0
