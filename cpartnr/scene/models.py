"""The house: rooms, doors and furniture, validated strictly (schemas.md, "Scene").

A scene holds no movable objects; those belong to an episode. Every room has an implicit
furniture ``floor_<room id>`` that supports ``on`` and stands at the room's centre.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from cpartnr.errors import FieldError
from cpartnr.io import Bool, Finite, SafeId

EPS = 1e-6
Relation = Literal["on", "within"]
FLOOR_PREFIX = "floor_"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Room(_Strict):
    """An axis-aligned rectangle in metres: corner (x, y), extent (width, depth)."""

    id: str = Field(min_length=1)
    type: str = Field(min_length=1)
    x: Finite
    y: Finite
    width: Finite = Field(gt=0)
    depth: Finite = Field(gt=0)

    @property
    def centre(self) -> tuple[float, float]:
        """The room's centre point (where Navigate[room] goes)."""
        return (self.x + self.width / 2, self.y + self.depth / 2)

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies in the rectangle, boundary included."""
        return (
            self.x - EPS <= x <= self.x + self.width + EPS
            and self.y - EPS <= y <= self.y + self.depth + EPS
        )

    def on_boundary(self, x: float, y: float) -> bool:
        """Whether the point lies on one of the four walls."""
        if not self.contains(x, y):
            return False
        return (
            abs(x - self.x) <= EPS
            or abs(x - (self.x + self.width)) <= EPS
            or abs(y - self.y) <= EPS
            or abs(y - (self.y + self.depth)) <= EPS
        )

    def overlaps(self, other: Room) -> bool:
        """Whether the two rectangles share an area (touching walls do not count)."""
        return (
            self.x < other.x + other.width - EPS
            and other.x < self.x + self.width - EPS
            and self.y < other.y + other.depth - EPS
            and other.y < self.y + self.depth - EPS
        )


class Door(_Strict):
    """A door: a point on the wall that two rooms share."""

    rooms: tuple[str, str]
    x: Finite
    y: Finite


class Furniture(_Strict):
    """A furniture: a point inside its room, supporting ``on`` and/or ``within``."""

    id: str = Field(min_length=1)
    type: str = Field(min_length=1)
    room: str
    x: Finite
    y: Finite
    supports: tuple[Relation, ...] = ("on",)
    articulated: Bool = False
    has_faucet: Bool = False

    @model_validator(mode="after")
    def _supports_non_empty(self) -> Furniture:
        if not self.supports:
            raise FieldError("supports", "must name at least one of 'on', 'within'")
        if len(set(self.supports)) != len(self.supports):
            raise FieldError("supports", "lists a relation twice")
        return self

    @property
    def is_floor(self) -> bool:
        """Whether this is a room's implicit floor."""
        return self.id.startswith(FLOOR_PREFIX)


def floor_id(room_id: str) -> str:
    """The id of a room's implicit floor furniture."""
    return f"{FLOOR_PREFIX}{room_id}"


class Scene(_Strict):
    """A house without movable objects; validated on construction."""

    scene_id: SafeId
    rooms: tuple[Room, ...] = Field(min_length=1)
    doors: tuple[Door, ...] = ()
    furniture: tuple[Furniture, ...] = ()

    @model_validator(mode="after")
    def _check(self) -> Scene:
        self._check_ids()
        rooms = {r.id: r for r in self.rooms}
        for i, a in enumerate(self.rooms):
            for j in range(i + 1, len(self.rooms)):
                b = self.rooms[j]
                if a.overlaps(b):
                    raise FieldError(f"rooms.{j}", f"rooms {a.id!r} and {b.id!r} overlap")
        for i, door in enumerate(self.doors):
            _check_door(i, door, rooms)
        for k, f in enumerate(self.furniture):
            room = rooms.get(f.room)
            if room is None:
                raise FieldError(f"furniture.{k}.room", f"unknown room {f.room!r}")
            if not room.contains(f.x, f.y):
                raise FieldError(
                    f"furniture.{k}", f"{f.id!r} at ({f.x}, {f.y}) lies outside room {f.room!r}"
                )
        self._check_connected()
        return self

    def _check_ids(self) -> None:
        seen: set[str] = set()
        # Each id with the field it comes from, so that a clash names the later one.
        names = [(r.id, f"rooms.{k}.id") for k, r in enumerate(self.rooms)]
        names += [(floor_id(r.id), f"rooms.{k}.id") for k, r in enumerate(self.rooms)]
        names += [(f.id, f"furniture.{k}.id") for k, f in enumerate(self.furniture)]
        for name, field in names:
            if name in seen:
                raise FieldError(field, f"id {name!r} is used twice (floors are implicit)")
            seen.add(name)

    def _check_connected(self) -> None:
        adjacency: dict[str, set[str]] = {r.id: set() for r in self.rooms}
        for door in self.doors:
            a, b = door.rooms
            adjacency[a].add(b)
            adjacency[b].add(a)
        start = self.rooms[0].id
        reached = {start}
        frontier = [start]
        while frontier:
            for nxt in adjacency[frontier.pop()]:
                if nxt not in reached:
                    reached.add(nxt)
                    frontier.append(nxt)
        missing = [r.id for r in self.rooms if r.id not in reached]
        if missing:
            raise FieldError("doors", f"rooms {missing} cannot be reached from {start!r}")

    @cached_property
    def room_by_id(self) -> dict[str, Room]:
        """Rooms by id."""
        return {r.id: r for r in self.rooms}

    @cached_property
    def all_furniture(self) -> tuple[Furniture, ...]:
        """The furniture of the file followed by each room's implicit floor."""
        floors = tuple(
            Furniture(
                id=floor_id(r.id),
                type="floor",
                room=r.id,
                x=r.centre[0],
                y=r.centre[1],
                supports=("on",),
            )
            for r in self.rooms
        )
        return self.furniture + floors

    @cached_property
    def furniture_by_id(self) -> dict[str, Furniture]:
        """Every furniture by id, floors included."""
        return {f.id: f for f in self.all_furniture}

    @cached_property
    def places(self) -> dict[str, tuple[tuple[float, float], str]]:
        """Point and room of every room (its centre) and furniture (floors included) by id.

        A room's id wins over a furniture's of the same name, as in the agents' lookups.
        """
        out: dict[str, tuple[tuple[float, float], str]] = {
            f.id: ((f.x, f.y), f.room) for f in self.all_furniture
        }
        out.update((r.id, (r.centre, r.id)) for r in self.rooms)
        return out

    @cached_property
    def furniture_of_room(self) -> dict[str, tuple[str, ...]]:
        """Furniture ids per room in file order, the room's floor last."""
        out: dict[str, list[str]] = {r.id: [] for r in self.rooms}
        for f in self.all_furniture:
            out[f.room].append(f.id)
        return {k: tuple(v) for k, v in out.items()}


def _check_door(index: int, door: Door, rooms: dict[str, Room]) -> None:
    a_id, b_id = door.rooms
    field = f"doors.{index}"
    if a_id == b_id:
        raise FieldError(f"{field}.rooms", f"joins room {a_id!r} to itself")
    for rid in (a_id, b_id):
        if rid not in rooms:
            raise FieldError(f"{field}.rooms", f"unknown room {rid!r}")
    a, b = rooms[a_id], rooms[b_id]
    on_both = a.on_boundary(door.x, door.y) and b.on_boundary(door.x, door.y)
    if not (on_both and _share_wall(a, b)):
        raise FieldError(
            field, f"({door.x}, {door.y}) is not on the wall that {a_id!r} and {b_id!r} share"
        )


def _share_wall(a: Room, b: Room) -> bool:
    """Whether two rooms touch along a wall of positive length (a corner is not a wall)."""
    x_overlap = min(a.x + a.width, b.x + b.width) - max(a.x, b.x)
    y_overlap = min(a.y + a.depth, b.y + b.depth) - max(a.y, b.y)
    return (abs(x_overlap) <= EPS and y_overlap > EPS) or (
        abs(y_overlap) <= EPS and x_overlap > EPS
    )


def load_scene(path: Path | str) -> Scene:
    """Load and validate a scene file; errors name the file, the field and the reason."""
    from cpartnr.io import load_json_model

    return load_json_model(Scene, path)
