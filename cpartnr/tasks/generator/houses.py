"""Procedural houses: rooms along a hallway, joined by doors, furnished by room type.

The layout is a hallway spine with the living quarters (living room, dining room,
kitchen, laundry) on one side and the private rooms (bedrooms, bathrooms, office,
closet) on the other, and an entryway at one end. Every side room has a door to the
hallway, so the house is connected; neighbouring living rooms are also joined (an open
plan), and a bedroom next to a bathroom sometimes is (an en-suite). Every house has a
kitchen with a sink, so every task that needs water can be done.

Sizes are multiples of 0.1 m and every coordinate is rounded to 2 decimals, so a house
is the same, byte for byte, on every machine.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from cpartnr.scene.models import Door, Furniture, Room, Scene
from cpartnr.tasks.generator.catalogue import FURNITURE, ROOMS

MIN_ROOMS = 6
MAX_ROOMS = 12
BASE_ROOMS = ("living_room", "kitchen", "bedroom", "bathroom", "hallway")
EXTRA_ROOMS = (
    "dining_room",
    "entryway",
    "bedroom",
    "office",
    "laundry_room",
    "bathroom",
    "bedroom",
    "closet",
)
LIVING_ORDER = ("living_room", "dining_room", "kitchen", "laundry_room")
OPEN_PLAN = {
    ("living_room", "dining_room"),
    ("dining_room", "kitchen"),
    ("kitchen", "laundry_room"),
}
INSET = 0.4  # furniture keeps this far from the walls
SPACING = 0.8  # and this far from other furniture and from doors, when it can


@dataclass
class _Box:
    type: str
    width: float
    depth: float
    x: float = 0.0
    y: float = 0.0


def room_types(rng: random.Random, n_rooms: int) -> list[str]:
    """The room types of a house of ``n_rooms`` rooms (always a kitchen, bathroom, ...)."""
    if not MIN_ROOMS <= n_rooms <= MAX_ROOMS:
        raise ValueError(f"a house has {MIN_ROOMS} to {MAX_ROOMS} rooms, not {n_rooms}")
    pool = list(EXTRA_ROOMS)
    extras = []
    # Most houses with a spare room have a dining room; the other extras are drawn evenly.
    if rng.random() < 0.8:
        extras.append(pool.pop(pool.index("dining_room")))
    extras += rng.sample(pool, n_rooms - len(BASE_ROOMS) - len(extras))
    return [*BASE_ROOMS, *extras]


def _tenth(rng: random.Random, bounds: tuple[float, float]) -> float:
    lo, hi = (round(b * 10) for b in bounds)
    return rng.randint(lo, hi) / 10


def _sides(rng: random.Random, types: list[str]) -> tuple[list[_Box], list[_Box]]:
    """The rooms of the living side (in open-plan order) and of the private side."""
    boxes = [
        _Box(t, _tenth(rng, ROOMS[t].width), _tenth(rng, ROOMS[t].depth))
        for t in types
        if t not in ("hallway", "entryway")
    ]
    living = sorted(
        (b for b in boxes if b.type in LIVING_ORDER), key=lambda b: LIVING_ORDER.index(b.type)
    )
    private = [b for b in boxes if b.type not in LIVING_ORDER]
    rng.shuffle(private)
    # Balance the two sides so that the hallway stays short.
    while sum(b.width for b in private) - sum(b.width for b in living) > 4.0:
        living.append(private.pop())
    if rng.random() < 0.5:
        living.reverse()
    return living, private


def _layout(
    rng: random.Random, types: list[str]
) -> tuple[list[_Box], list[tuple[int, int, float, float]]]:
    """Place the rooms; return them (hallway first) and doors as (room a, room b, x, y)."""
    living, private = _sides(rng, types)
    hall_depth = _tenth(rng, ROOMS["hallway"].depth)
    length = max(sum(b.width for b in living), sum(b.width for b in private), 3.0)
    hall = _Box("hallway", round(length, 1), hall_depth)
    boxes = [hall]
    doors: list[tuple[int, int, float, float]] = []
    below, above = (living, private) if rng.random() < 0.5 else (private, living)
    for side, is_below in ((below, True), (above, False)):
        x = 0.0
        prev: int | None = None
        for box in side:
            box.x = round(x, 1)
            box.y = round(-box.depth, 1) if is_below else hall_depth
            x += box.width
            boxes.append(box)
            k = len(boxes) - 1
            doors.append((0, k, round(box.x + box.width / 2, 2), 0.0 if is_below else hall_depth))
            if prev is not None and _joined(rng, boxes[prev].type, box.type):
                reach = min(boxes[prev].depth, box.depth) / 2
                doors.append((prev, k, box.x, round(-reach if is_below else hall_depth + reach, 2)))
            prev = k
    if "entryway" in types:
        entry = _Box("entryway", _tenth(rng, ROOMS["entryway"].width), 0.0)
        entry.depth = max(_tenth(rng, ROOMS["entryway"].depth), hall_depth)
        entry.x = round(-entry.width, 1)
        entry.y = round(hall_depth / 2 - entry.depth / 2, 2)
        boxes.append(entry)
        doors.append((0, len(boxes) - 1, 0.0, round(hall_depth / 2, 2)))
    return boxes, doors


def _joined(rng: random.Random, a: str, b: str) -> bool:
    if (a, b) in OPEN_PLAN or (b, a) in OPEN_PLAN:
        return True
    return {a, b} == {"bedroom", "bathroom"} and rng.random() < 0.4


def _room_ids(boxes: list[_Box]) -> list[str]:
    counts: dict[str, int] = {}
    ids = []
    for box in boxes:
        counts[box.type] = counts.get(box.type, 0) + 1
        ids.append(f"{box.type}_{counts[box.type]}")
    return ids


def _spot(rng: random.Random, room: Room, taken: list[tuple[float, float]]) -> tuple[float, float]:
    """A point inside the room, away from the walls and, if possible, from ``taken``."""
    lo_x, hi_x = (
        room.x + min(INSET, room.width / 2),
        room.x + room.width - min(INSET, room.width / 2),
    )
    lo_y, hi_y = (
        room.y + min(INSET, room.depth / 2),
        room.y + room.depth - min(INSET, room.depth / 2),
    )
    best = (round(lo_x, 2), round(lo_y, 2))
    best_gap = -1.0
    for _ in range(30):
        p = (round(rng.uniform(lo_x, hi_x), 2), round(rng.uniform(lo_y, hi_y), 2))
        gap = min((math.dist(p, q) for q in taken), default=math.inf)
        if gap >= SPACING:
            return p
        if gap > best_gap:
            best, best_gap = p, gap
    return best


def _furnish(rng: random.Random, rooms: list[Room], doors: list[Door]) -> list[Furniture]:
    furniture: list[Furniture] = []
    for room in rooms:
        taken = [(d.x, d.y) for d in doors if room.id in d.rooms]
        for ftype, lo, hi in ROOMS[room.type].furniture:
            kind = FURNITURE[ftype]
            for _ in range(rng.randint(lo, hi)):
                x, y = _spot(rng, room, taken)
                taken.append((x, y))
                furniture.append(
                    Furniture(
                        id=f"{ftype}_{len(furniture)}",
                        type=ftype,
                        room=room.id,
                        x=x,
                        y=y,
                        supports=kind.supports,
                        articulated=kind.articulated,
                        has_faucet=kind.has_faucet,
                    )
                )
    return furniture


def generate_house(rng: random.Random, scene_id: str, n_rooms: int) -> Scene:
    """A furnished, connected house of ``n_rooms`` rooms with non-negative coordinates."""
    types = room_types(rng, n_rooms)
    boxes, raw_doors = _layout(rng, types)
    dx = -min(b.x for b in boxes)
    dy = -min(b.y for b in boxes)
    ids = _room_ids(boxes)
    rooms = [
        Room(
            id=rid,
            type=b.type,
            x=round(b.x + dx, 2),
            y=round(b.y + dy, 2),
            width=round(b.width, 2),
            depth=round(b.depth, 2),
        )
        for rid, b in zip(ids, boxes, strict=True)
    ]
    doors = [
        Door(rooms=(ids[a], ids[b]), x=round(x + dx, 2), y=round(y + dy, 2))
        for a, b, x, y in raw_doors
    ]
    return Scene(
        scene_id=scene_id,
        rooms=tuple(rooms),
        doors=tuple(doors),
        furniture=tuple(_furnish(rng, rooms, doors)),
    )
