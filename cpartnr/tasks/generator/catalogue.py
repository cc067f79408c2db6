"""What a generated house and its episodes are made of: rooms, furniture, movable objects.

Plain data. Every furniture type has one fixed set of supported relations, so a phrase
such as "a cabinet" names furniture that all support the same relations; every object
type lists the states it affords and the furniture it plausibly stands on or in.
Furniture and object type names are distinct nouns (no "coffee table" beside "table"),
so an instruction that says "a table" means exactly the furniture of type ``table``.
"""

from __future__ import annotations

from dataclasses import dataclass

from cpartnr.scene.models import Relation

Home = tuple[str, Relation]
"""(furniture type, relation): where an object type plausibly stands."""


@dataclass(frozen=True)
class FurnitureType:
    """A kind of furniture: what it supports, whether it opens, whether it has a faucet."""

    supports: tuple[Relation, ...]
    articulated: bool = False
    has_faucet: bool = False


@dataclass(frozen=True)
class RoomType:
    """A kind of room: its size range in metres and its furniture as (type, min, max)."""

    width: tuple[float, float]
    depth: tuple[float, float]
    furniture: tuple[tuple[str, int, int], ...]


@dataclass(frozen=True)
class ObjectType:
    """A kind of movable object: afforded states, plausible homes and rooms, water to clean."""

    states: tuple[str, ...]
    homes: tuple[Home, ...]
    rooms: tuple[str, ...]
    needs_water: bool = False


ON: Relation = "on"
WITHIN: Relation = "within"

FURNITURE: dict[str, FurnitureType] = {
    "table": FurnitureType((ON,)),
    "counter": FurnitureType((ON,)),
    "sink": FurnitureType((ON,), has_faucet=True),
    "stove": FurnitureType((ON,)),
    "cabinet": FurnitureType((ON, WITHIN), articulated=True),
    "fridge": FurnitureType((WITHIN,), articulated=True),
    "shelf": FurnitureType((ON,)),
    "sofa": FurnitureType((ON,)),
    "chair": FurnitureType((ON,)),
    "bed": FurnitureType((ON,)),
    "nightstand": FurnitureType((ON, WITHIN), articulated=True),
    "chest_of_drawers": FurnitureType((ON, WITHIN), articulated=True),
    "wardrobe": FurnitureType((WITHIN,), articulated=True),
    "desk": FurnitureType((ON,)),
    "tv_stand": FurnitureType((ON,)),
    "bench": FurnitureType((ON,)),
    "shoe_rack": FurnitureType((ON,)),
    "bathtub": FurnitureType((WITHIN,)),
    "washing_machine": FurnitureType((WITHIN,), articulated=True),
    "floor": FurnitureType((ON,)),
}
"""Furniture types; ``floor`` is the implicit floor of every room."""

ROOMS: dict[str, RoomType] = {
    "kitchen": RoomType(
        (3.2, 5.0),
        (3.0, 4.5),
        (("counter", 1, 2), ("sink", 1, 1), ("cabinet", 1, 2), ("fridge", 1, 1), ("stove", 0, 1)),
    ),
    "living_room": RoomType(
        (4.0, 6.5),
        (3.8, 5.5),
        (("sofa", 1, 1), ("table", 1, 2), ("tv_stand", 0, 1), ("shelf", 0, 1), ("chair", 0, 2)),
    ),
    "dining_room": RoomType(
        (3.0, 4.5), (3.0, 4.5), (("table", 1, 1), ("chair", 1, 2), ("cabinet", 0, 1))
    ),
    "bedroom": RoomType(
        (3.0, 4.5),
        (3.0, 4.2),
        (
            ("bed", 1, 1),
            ("nightstand", 1, 2),
            ("chest_of_drawers", 0, 1),
            ("wardrobe", 0, 1),
            ("chair", 0, 1),
        ),
    ),
    "bathroom": RoomType(
        (2.0, 3.0), (2.0, 3.0), (("sink", 1, 1), ("cabinet", 0, 1), ("bathtub", 0, 1))
    ),
    "hallway": RoomType((0.0, 0.0), (1.4, 2.0), (("shelf", 0, 1), ("bench", 1, 1))),
    "office": RoomType(
        (2.6, 3.6),
        (2.6, 3.6),
        (("desk", 1, 1), ("chair", 1, 1), ("shelf", 1, 1), ("cabinet", 0, 1)),
    ),
    "laundry_room": RoomType(
        (2.0, 3.0), (2.0, 3.0), (("washing_machine", 1, 1), ("shelf", 1, 1), ("sink", 0, 1))
    ),
    "entryway": RoomType((2.0, 3.0), (2.2, 3.2), (("shoe_rack", 1, 1), ("bench", 0, 1))),
    "closet": RoomType((1.6, 2.4), (1.6, 2.4), (("shelf", 1, 1), ("wardrobe", 0, 1))),
}
"""Room types; the hallway's width is the length of the house."""

_CUPLIKE: tuple[Home, ...] = (
    ("counter", ON),
    ("table", ON),
    ("sink", ON),
    ("cabinet", WITHIN),
    ("shelf", ON),
    ("desk", ON),
    ("nightstand", ON),
)
_DISHES: tuple[Home, ...] = (("counter", ON), ("sink", ON), ("cabinet", WITHIN), ("table", ON))
_COOKWARE: tuple[Home, ...] = (("counter", ON), ("sink", ON), ("cabinet", WITHIN), ("stove", ON))
_FOOD: tuple[Home, ...] = (("counter", ON), ("table", ON), ("fridge", WITHIN))
_DEVICE: tuple[Home, ...] = (("table", ON), ("desk", ON), ("nightstand", ON), ("shelf", ON))
_DECOR: tuple[Home, ...] = (
    ("table", ON),
    ("shelf", ON),
    ("tv_stand", ON),
    ("chest_of_drawers", ON),
)
_SMALL: tuple[Home, ...] = (("table", ON), ("bench", ON), ("nightstand", ON), ("desk", ON))

_EAT = ("kitchen", "dining_room", "living_room")
_COOK = ("kitchen",)
_LIVE = ("living_room", "bedroom", "office", "dining_room")
_DECORATE = ("living_room", "dining_room", "bedroom", "hallway", "entryway", "office")
_WEAR = ("entryway", "hallway", "closet", "bedroom")
_PLAY = ("bedroom", "living_room")
_CARRY = ("entryway", "hallway", "living_room", "bedroom", "office", "kitchen")
_WASH = ("bathroom", "laundry_room", "closet", "bedroom")
_STORE = ("closet", "office", "hallway", "laundry_room", "bedroom", "living_room")

OBJECTS: dict[str, ObjectType] = {
    "cup": ObjectType(("is_clean", "is_filled"), _CUPLIKE, (*_EAT, "office"), needs_water=True),
    "mug": ObjectType(("is_clean", "is_filled"), _CUPLIKE, (*_EAT, "office"), needs_water=True),
    "glass": ObjectType(("is_clean", "is_filled"), _CUPLIKE, (*_EAT, "bedroom"), needs_water=True),
    "plate": ObjectType(("is_clean",), _DISHES, _EAT, needs_water=True),
    "bowl": ObjectType(("is_clean", "is_filled"), _DISHES, _EAT, needs_water=True),
    "pan": ObjectType(("is_clean",), _COOKWARE, _COOK, needs_water=True),
    "pot": ObjectType(("is_clean", "is_filled"), _COOKWARE, _COOK, needs_water=True),
    "spatula": ObjectType(("is_clean",), _COOKWARE, _COOK, needs_water=True),
    "kettle": ObjectType(
        ("is_filled", "is_powered_on"), (("counter", ON), ("stove", ON), ("table", ON)), _EAT
    ),
    "toaster": ObjectType(("is_powered_on",), (("counter", ON), ("table", ON)), _EAT),
    "jug": ObjectType(
        ("is_clean", "is_filled"), (*_FOOD, ("cabinet", WITHIN)), _EAT, needs_water=True
    ),
    "bottle": ObjectType(("is_filled",), (*_FOOD, ("desk", ON), ("nightstand", ON)), _LIVE + _COOK),
    "watering_can": ObjectType(
        ("is_filled",),
        (("floor", ON), ("shelf", ON), ("bench", ON)),
        ("living_room", "hallway", "entryway", "laundry_room"),
    ),
    "apple": ObjectType((), _FOOD, _EAT),
    "banana": ObjectType((), _FOOD, _EAT),
    "bread": ObjectType((), (("counter", ON), ("table", ON), ("cabinet", WITHIN)), _EAT),
    "lamp": ObjectType(("is_powered_on",), (*_DEVICE, ("tv_stand", ON)), _LIVE),
    "laptop": ObjectType(("is_powered_on",), (*_DEVICE, ("sofa", ON), ("bed", ON)), _LIVE),
    "phone": ObjectType(("is_powered_on",), (*_DEVICE, ("sofa", ON), ("counter", ON)), _CARRY),
    "radio": ObjectType(("is_powered_on",), (*_DEVICE, ("counter", ON)), (*_LIVE, "kitchen")),
    "vase": ObjectType(("is_clean",), (*_DECOR, ("cabinet", ON)), _DECORATE),
    "candle": ObjectType((), (*_DECOR, ("nightstand", ON), ("cabinet", WITHIN)), _DECORATE),
    "picture_frame": ObjectType((), (*_DECOR, ("desk", ON), ("nightstand", ON)), _DECORATE),
    "book": ObjectType((), (*_DEVICE, ("bed", ON), ("sofa", ON)), _LIVE),
    "notebook": ObjectType((), (*_DEVICE, ("nightstand", WITHIN), ("bed", ON)), _LIVE),
    "cushion": ObjectType(
        ("is_clean",),
        (("sofa", ON), ("bed", ON), ("chair", ON), ("bench", ON), ("floor", ON)),
        ("living_room", "bedroom", "hallway", "entryway"),
    ),
    "towel": ObjectType(
        ("is_clean",),
        (("shelf", ON), ("bathtub", WITHIN), ("washing_machine", WITHIN), ("cabinet", WITHIN)),
        _WASH,
    ),
    "shoe": ObjectType(
        ("is_clean",),
        (("shoe_rack", ON), ("floor", ON), ("bench", ON), ("wardrobe", WITHIN)),
        _WEAR,
    ),
    "hat": ObjectType(
        (), (("bench", ON), ("shelf", ON), ("wardrobe", WITHIN), ("shoe_rack", ON)), _WEAR
    ),
    "stuffed_toy": ObjectType(
        ("is_clean",),
        (("bed", ON), ("sofa", ON), ("shelf", ON), ("floor", ON), ("chest_of_drawers", WITHIN)),
        _PLAY,
    ),
    "toy_car": ObjectType((), (("floor", ON), ("shelf", ON), ("table", ON), ("bed", ON)), _PLAY),
    "keychain": ObjectType(
        (), (*_SMALL, ("shoe_rack", ON), ("counter", ON), ("nightstand", WITHIN)), _CARRY
    ),
    "remote": ObjectType(
        (), (("sofa", ON), ("table", ON), ("tv_stand", ON), ("nightstand", ON)), _PLAY
    ),
    "wallet": ObjectType((), (*_SMALL, ("chest_of_drawers", WITHIN)), _CARRY),
    "basket": ObjectType((), (("floor", ON), ("shelf", ON), ("bench", ON)), _STORE),
    "box": ObjectType(
        (), (("shelf", ON), ("floor", ON), ("desk", ON), ("wardrobe", WITHIN)), _STORE
    ),
    "soap": ObjectType(
        (),
        (("sink", ON), ("shelf", ON), ("bathtub", WITHIN), ("cabinet", WITHIN)),
        ("bathroom", "laundry_room"),
    ),
}
"""Movable object types: afforded states (a subset of ``is_clean``, ``is_filled``,
``is_powered_on``), plausible homes, and the room types they belong in."""

ROOM_NOUNS: dict[str, str] = {t: t.replace("_", " ") for t in ROOMS}
"""How an instruction names a room type."""

PLURALS: dict[str, str] = {
    "shelf": "shelves",
    "bench": "benches",
    "chest of drawers": "chests of drawers",
    "glass": "glasses",
    "box": "boxes",
    "watering can": "watering cans",
}
"""Irregular plurals; every other noun takes an ``s``."""

NOUNS: dict[str, str] = {"tv_stand": "TV stand"}
"""Nouns that are not simply the type with spaces."""


def noun(type_name: str) -> str:
    """The singular noun of a furniture, object or room type."""
    return NOUNS.get(type_name, type_name.replace("_", " "))


def plural(type_name: str) -> str:
    """The plural noun of a type."""
    word = noun(type_name)
    return PLURALS.get(word, word + "s")
