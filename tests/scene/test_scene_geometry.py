"""Geometry laws on the tiny house and on random grid houses (Hypothesis)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.scene.geometry import Geometry, WalkPath, distance
from cpartnr.scene.models import Door, Room, Scene, load_scene

DATA = Path(__file__).resolve().parents[1] / "data"
TINY = load_scene(DATA / "tiny_scene.json")
TINY_GEOMETRY = Geometry(TINY)
TOL = 1e-9
Point = tuple[float, float]


@st.composite
def grid_houses(draw: st.DrawFn) -> Scene:
    """A valid house: a grid of rooms, a comb of doors that joins them all, extra doors."""
    widths = draw(st.lists(st.floats(2.0, 6.0), min_size=1, max_size=3))
    depths = draw(st.lists(st.floats(2.0, 6.0), min_size=1, max_size=3))
    xs = [sum(widths[:j]) for j in range(len(widths) + 1)]
    ys = [sum(depths[:i]) for i in range(len(depths) + 1)]
    rooms = [
        Room(id=f"room_{i}_{j}", type="room", x=xs[j], y=ys[i], width=w, depth=d)
        for i, d in enumerate(depths)
        for j, w in enumerate(widths)
    ]
    where = st.floats(0.1, 0.9)
    doors = []
    for i in range(len(depths)):
        for j in range(len(widths) - 1):
            # Row 0 always joins left to right; other rows only sometimes.
            if i == 0 or draw(st.booleans()):
                y = ys[i] + draw(where) * depths[i]
                doors.append(Door(rooms=(f"room_{i}_{j}", f"room_{i}_{j + 1}"), x=xs[j + 1], y=y))
    for i in range(len(depths) - 1):
        for j in range(len(widths)):
            x = xs[j] + draw(where) * widths[j]
            doors.append(Door(rooms=(f"room_{i}_{j}", f"room_{i + 1}_{j}"), x=x, y=ys[i + 1]))
    return Scene(scene_id="grid", rooms=tuple(rooms), doors=tuple(doors))


@st.composite
def points_in(draw: st.DrawFn, scene: Scene) -> Point:
    """A point strictly inside a room of the scene."""
    room = draw(st.sampled_from(scene.rooms))
    u, v = draw(st.floats(0.01, 0.99)), draw(st.floats(0.01, 0.99))
    return (room.x + u * room.width, room.y + v * room.depth)


@st.composite
def houses_with_points(draw: st.DrawFn) -> tuple[Geometry, Point, Point, Point]:
    geometry = TINY_GEOMETRY if draw(st.booleans()) else Geometry(draw(grid_houses()))
    a, b, c = (draw(points_in(geometry.scene)) for _ in range(3))
    return geometry, a, b, c


def close(x: float, y: float) -> bool:
    return math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9)


@settings(max_examples=200, deadline=None)
@given(case=houses_with_points())
def test_path_length_is_a_metric_no_shorter_than_a_straight_line(
    case: tuple[Geometry, Point, Point, Point],
) -> None:
    g, a, b, c = case
    ab = g.path_length(a, b)
    assert ab >= distance(a, b) - TOL
    assert close(ab, g.path_length(b, a))
    assert g.path_length(a, a) == 0.0
    assert g.path_length(a, c) <= ab + g.path_length(b, c) + 1e-7
    assert close(g.path(a, b).length, ab)


@settings(max_examples=200, deadline=None)
@given(case=houses_with_points(), fractions=st.lists(st.floats(0.0, 1.0), max_size=8))
def test_walk_path_points_and_rooms(
    case: tuple[Geometry, Point, Point, Point], fractions: list[float]
) -> None:
    g, a, b, _ = case
    path = g.path(a, b)
    assert path.point_at(0) == a and path.point_at(path.length) == b
    assert path.room_at(0) == g.room_of(a) and path.room_at(path.length) == g.room_of(b)
    for f in [*fractions, 0.0, 1.0]:
        walked = f * path.length
        room = path.room_at(walked)
        assert room in path.rooms
        assert g.scene.room_by_id[room].contains(*path.point_at(walked))
    assert_legs_inside_their_rooms(g, path)


def assert_legs_inside_their_rooms(g: Geometry, path: WalkPath) -> None:
    assert len(path.rooms) == len(path.points) - 1
    for i, room_id in enumerate(path.rooms):
        room = g.scene.room_by_id[room_id]
        assert room.contains(*path.points[i]) and room.contains(*path.points[i + 1])


def test_known_distances_in_the_tiny_house() -> None:
    g = TINY_GEOMETRY
    # Kitchen to the living-room table, straight along y = 2.5 through both doors.
    path = g.path((2.0, 2.5), (12.0, 2.5))
    assert close(path.length, 10.0)
    assert path.rooms == ("kitchen_1", "hallway_1", "living_room_1")
    # On the door point (4 m on) the walker still counts as in the room it came from.
    assert path.room_at(4.0) == "kitchen_1" and path.room_at(4.5) == "hallway_1"
    assert path.point_at(4.5) == pytest.approx((6.5, 2.5))
    # Bedroom bed to kitchen counter: through the door at (3, 5).
    expected = distance((3.0, 8.0), (3.0, 5.0)) + distance((3.0, 5.0), (1.0, 1.0))
    assert close(g.path_length((3.0, 8.0), (1.0, 1.0)), expected)
    # Within one room: the straight line.
    assert close(g.path_length((1.0, 1.0), (5.0, 4.0)), 5.0)


def test_room_of() -> None:
    assert TINY_GEOMETRY.room_of((7.0, 1.0)) == "hallway_1"
    assert TINY_GEOMETRY.room_of((6.0, 2.5)) == "kitchen_1"  # a door point: first room wins
    with pytest.raises(ValueError, match="lies in no room"):
        TINY_GEOMETRY.room_of((12.0, 8.0))


def test_point_at_clamps() -> None:
    path = TINY_GEOMETRY.path((2.0, 2.5), (12.0, 2.5))
    assert path.point_at(-1.0) == (2.0, 2.5) and path.point_at(99.0) == (12.0, 2.5)
    assert path.room_at(-1.0) == "kitchen_1" and path.room_at(99.0) == "living_room_1"
    still = TINY_GEOMETRY.path((2.0, 2.5), (2.0, 2.5))
    assert still.length == 0.0 and still.point_at(1.0) == (2.0, 2.5)
