"""Words for generated tasks: how objects, furniture and rooms are named, and instructions.

A phrase always means exactly the handles it stands for:

- an object is "the <type>" when it is the only one of its type in the episode,
  otherwise "the <type> in the <room>" or "the <type> on the <furniture>" when that names
  it alone (:func:`reference_options` lists the references that do);
- a group of same-type objects is "two of the cups" (every cup of the episode);
- a target set is "the kitchen counter" (one member) or "a table in the living room" /
  "one of the shelves" (any member).

Order words ("then", "after that", "once you have", "first", "finally") appear only in
temporal tasks; other tasks join their clauses with "and" or "also".
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from cpartnr.tasks.generator.catalogue import OBJECTS, ROOM_NOUNS, noun, plural
from cpartnr.tasks.generator.goals import (
    Goal,
    Move,
    MoveSome,
    MoveTogether,
    NextTo,
    NextToSome,
    Obj,
    Pour,
    SceneIndex,
    State,
    Target,
)

Form = Literal["base", "participle"]
ORDER_WORDS = ("then", "after that", "once you have", "first", "finally")
NUMBERS = {2: "two", 3: "three"}
# (base, participle) of the verbs per kind of target.
PUT_ON = (("put", "put"), ("place", "placed"), ("set", "set"))
MOVE_TO = (("move", "moved"), ("bring", "brought"), ("take", "taken"))
PUT_IN = (("put", "put"), ("place", "placed"), ("store", "stored"))
# (base, participle, particle): "turn on the lamp" / "turn it on".
STATE_VERBS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "is_clean/water": (("wash", "washed", ""), ("clean", "cleaned", ""), ("rinse", "rinsed", "")),
    "is_clean/dry": (("clean", "cleaned", ""), ("wipe", "wiped", ""), ("dust", "dusted", "off")),
    "is_filled": (("fill", "filled", ""), ("fill", "filled", "up")),
    "is_powered_on": (
        ("turn", "turned", "on"),
        ("switch", "switched", "on"),
        ("power", "powered", "on"),
    ),
    "is_powered_off": (("turn", "turned", "off"), ("switch", "switched", "off")),
}


@dataclass(frozen=True)
class Ref:
    """How one object is named: by type alone, by its room, or by its furniture."""

    kind: Literal["type", "room", "furniture"]
    room_type: str | None = None


def reference_options(obj: Obj, objects: Sequence[Obj], index: SceneIndex) -> list[Ref]:
    """The references that name ``obj`` and no other object of the episode."""
    same_type = [o for o in objects if o is not obj and o.type == obj.type]
    rt = index.room_type_of(obj.furniture)
    out: list[Ref] = []
    if not same_type:
        out.append(Ref("type"))
    if len(index.rooms_of_type[rt]) == 1 and all(
        o.furniture.room != obj.furniture.room for o in same_type
    ):
        out.append(Ref("room", rt))
    alone = all(o.furniture.id != obj.furniture.id or o.relation != obj.relation for o in same_type)
    if alone:
        for spec in (None, rt):
            if index.furniture_set(obj.furniture.type, spec) == (obj.furniture,):
                out.append(Ref("furniture", spec))
    return out


def _a(word: str) -> str:
    """The word with its indefinite article."""
    return ("an " if word[0] in "aeiou" else "a ") + word


def _room(room_type: str) -> str:
    return ROOM_NOUNS[room_type]


def _rooms(room_type: str) -> str:
    return _room(room_type) + ("es" if room_type.endswith("s") else "s")


class Renderer:
    """Renders goals into one instruction; object references are chosen once per object."""

    def __init__(
        self,
        rng: random.Random,
        index: SceneIndex,
        objects: Sequence[Obj],
        beside: Sequence[Obj] = (),
    ) -> None:
        self.rng = rng
        self.index = index
        self.objects = list(objects)
        self._refs: dict[int, Ref] = {}
        # Objects named after "next to" in a clause that already names their furniture.
        self._beside = {id(o) for o in beside}

    # --- names -----------------------------------------------------------------------

    def furniture_set(self, ftype: str, room_type: str | None, same: bool = False) -> str:
        """A furniture set: "the sofa", "the kitchen counter", "a table in the living room"."""
        n = len(self.index.furniture_set(ftype, room_type))
        one_room = room_type is not None and len(self.index.rooms_of_type[room_type]) == 1
        if ftype == "floor":
            return self._floor_set(room_type, n, one_room, same)
        f, fs = noun(ftype), plural(ftype)
        if same:
            det = "the same"
            if room_type is None:
                return f"{det} {f}"
            return self.rng.choice(
                [
                    f"{det} {_room(room_type)} {f}",
                    f"{det} {f} in "
                    + (f"the {_room(room_type)}" if one_room else _a(_room(room_type))),
                ]
            )
        if room_type is None:
            return (
                f"the {f}" if n == 1 else self.rng.choice([_a(f), f"one of the {fs}", f"any {f}"])
            )
        room = _room(room_type)
        if n == 1:
            shapes = [f"the {room} {f}"] + ([f"the {f} in the {room}"] if one_room else [])
            return self.rng.choice(shapes)
        where = f"the {room}" if one_room else _a(room)
        return self.rng.choice(
            [f"{_a(f)} in {where}", f"one of the {room} {fs}", f"any {room} {f}"]
        )

    def _floor_set(self, room_type: str | None, n: int, one_room: bool, same: bool) -> str:
        if room_type is None:
            return "the same floor" if same else "the floor"
        room = _room(room_type)
        if same:
            return f"the floor of the same {room}"
        if n == 1:
            return self.rng.choice([f"the {room} floor", f"the floor of the {room}"])
        return self.rng.choice(
            [f"the floor of a {room}", f"the floor of one of the {_rooms(room_type)}"]
        )

    def room_set(self, room_type: str) -> str:
        """A room set: "the kitchen", "a bedroom", "one of the bathrooms"."""
        if len(self.index.rooms_of_type[room_type]) == 1:
            return f"the {_room(room_type)}"
        return self.rng.choice([_a(_room(room_type)), f"one of the {_rooms(room_type)}"])

    def obj(self, o: Obj, moved: bool = False) -> str:
        """The object's reference; the same reference at every mention of the object.

        A moved object's location reads as a source ("the cup from the kitchen"), any
        other as an attribute ("the cup in the kitchen").
        """
        if id(o) not in self._refs:
            options = reference_options(o, self.objects, self.index)
            if id(o) in self._beside:
                options = [r for r in options if r.kind != "furniture"]
            if not options:
                raise ValueError(f"object {o.id or o.type} cannot be named uniquely")
            by_type = [r for r in options if r.kind == "type"]
            if by_type and self.rng.random() < 0.75:
                self._refs[id(o)] = by_type[0]
            else:
                self._refs[id(o)] = self.rng.choice(
                    [r for r in options if r.kind != "type"] or by_type
                )
        return self._say_ref(o, self._refs[id(o)], moved)

    def _say_ref(self, o: Obj, ref: Ref, moved: bool) -> str:
        name = f"the {noun(o.type)}"
        if ref.kind == "type":
            return name
        if ref.kind == "room":
            return f"{name} {'from' if moved else 'in'} the {_room(str(ref.room_type))}"
        f = noun(o.furniture.type)
        where = f"the {f}" if ref.room_type is None else f"the {_room(ref.room_type)} {f}"
        if o.furniture.is_floor:
            where = f"the {_room(str(ref.room_type))} floor"
        prep = "from" if moved else ("on" if o.relation == "on" else "in")
        return f"{name} {prep} {where}"

    def group(self, objs: Sequence[Obj], number: int) -> str:
        """A same-type group: "both cups", "two of the three plates", "all three books"."""
        many = plural(objs[0].type)
        if number == len(objs):
            if number == 2:
                return self.rng.choice([f"both {many}", f"the two {many}"])
            return self.rng.choice(
                [f"all {NUMBERS[number]} {many}", f"the {NUMBERS[number]} {many}"]
            )
        return self.rng.choice(
            [
                f"{NUMBERS[number]} of the {many}",
                f"{NUMBERS[number]} of the {NUMBERS[len(objs)]} {many}",
            ]
        )

    # --- clauses ---------------------------------------------------------------------

    def _to(self, target: Target, form: Form, what: str) -> str:
        """'<verb> <what> <prep> <target>' for a placement target."""
        i = 1 if form == "participle" else 0
        if target.kind == "floor":
            return f"{self.rng.choice(PUT_ON)[i]} {what} on the floor"
        if target.kind == "room":
            pair = self.rng.choice((*MOVE_TO, ("put", "put")))
            prep = "in" if pair[0] == "put" else "to"
            return f"{pair[i]} {what} {prep} {self.room_set(str(target.room_type))}"
        where = self.furniture_set(str(target.ftype), target.room_type)
        if target.relation == "within":
            pair = self.rng.choice(PUT_IN)
            return f"{pair[i]} {what} {self.rng.choice(['in', 'inside', 'into'])} {where}"
        pair = self.rng.choice((*PUT_ON, *MOVE_TO))
        prep = "to" if pair in MOVE_TO else self.rng.choice(["on", "onto"])
        return f"{pair[i]} {what} {prep} {where}"

    def _name(self, o: Obj, pronoun: Obj | None, moved: bool = True) -> str:
        return "it" if o is pronoun else self.obj(o, moved)

    def clause(self, goal: Goal, form: Form, pronoun: Obj | None) -> str:
        """One goal in words, as an imperative (``base``) or after "you have" (``participle``)."""
        i = 1 if form == "participle" else 0
        if isinstance(goal, Move):
            names = [self._name(o, pronoun) for o in goal.objects]
            return self._to(goal.target, form, join_and(names))
        if isinstance(goal, MoveSome):
            what = (
                "them"
                if pronoun is not None and pronoun in goal.objects
                else self.group(goal.objects, goal.number)
            )
            return self._to(goal.target, form, what)
        if isinstance(goal, MoveTogether):
            a, b = (self._name(o, pronoun) for o in goal.objects)
            verb = self.rng.choice(PUT_IN if goal.target.relation == "within" else PUT_ON)[i]
            prep = "in" if goal.target.relation == "within" else "on"
            if goal.style == "different_arg":
                where = self._different(str(goal.target.ftype), goal.target.room_type)
            else:
                where = self.furniture_set(str(goal.target.ftype), goal.target.room_type, True)
            return f"{verb} {a} and {b} {prep} {where}"
        if isinstance(goal, NextToSome):
            verb = self.rng.choice((*PUT_ON, ("move", "moved")))[i]
            beside = self.rng.choice(["next to", "beside"])
            group = self.group(goal.objects, goal.number)
            return f"{verb} {group} {beside} {self._name(goal.b, pronoun, moved=False)}"
        if isinstance(goal, Pour):
            verb = "poured" if form == "participle" else "pour"
            source = self._name(goal.source, pronoun, moved=False)
            water = self.rng.choice(["water ", "the water "])
            into = self._name(goal.obj, pronoun, moved=False)
            return f"{verb} {water}from {source} into {into}"
        if isinstance(goal, NextTo):
            return self._next_to(goal, form, pronoun)
        return self._state(goal, form, pronoun)

    def _different(self, ftype: str, room_type: str | None) -> str:
        """Two members of a furniture set: "two different tables (in the living room)"."""
        fs = plural(ftype)
        if room_type is None:
            return self.rng.choice([f"two different {fs}", f"different {fs}"])
        one_room = len(self.index.rooms_of_type[room_type]) == 1
        where = f"the {_room(room_type)}" if one_room else _a(_room(room_type))
        return self.rng.choice(
            [f"two different {_room(room_type)} {fs}", f"different {fs} in {where}"]
        )

    def _next_to(self, goal: NextTo, form: Form, pronoun: Obj | None) -> str:
        i = 1 if form == "participle" else 0
        a = self._name(goal.a, pronoun)
        b = self._name(goal.b, pronoun, moved=goal.both)
        beside = self.rng.choice(["next to", "beside"])
        if goal.target is None:
            verb = self.rng.choice((*PUT_ON, ("move", "moved")))[i]
            return f"{verb} {a} {beside} {b}"
        where = self.furniture_set(str(goal.target.ftype), goal.target.room_type)
        verb = self.rng.choice(PUT_ON)[i]
        if goal.both:
            return self.rng.choice(
                [
                    f"{verb} {a} and {b} {beside} each other on {where}",
                    f"{verb} {a} and {b} on {where}, {beside} each other",
                ]
            )
        if b != f"the {noun(goal.b.type)}":  # b's own location words would run into the target's
            return f"{verb} {a} on {where}, {beside} {b}"
        return self.rng.choice(
            [f"{verb} {a} on {where} {beside} {b}", f"{verb} {a} {beside} {b} on {where}"]
        )

    def _state(self, goal: State, form: Form, pronoun: Obj | None) -> str:
        key: str = goal.function
        if key == "is_clean":
            key += "/water" if OBJECTS[goal.obj.type].needs_water else "/dry"
        base, participle, particle = self.rng.choice(STATE_VERBS[key])
        verb = participle if form == "participle" else base
        what = self._name(goal.obj, pronoun, moved=False)
        extra = (
            " with water"
            if goal.function == "is_filled" and not particle and self.rng.random() < 0.5
            else ""
        )
        if not particle:
            return f"{verb} {what}{extra}"
        if what == "it" or (" " not in what[4:] and self.rng.random() < 0.3):
            return f"{verb} {what} {particle}"
        return f"{verb} {particle} {what}"

    # --- instructions ----------------------------------------------------------------

    def step(
        self, goals: Sequence[Goal], form: Form, previous: Obj | None
    ) -> tuple[str, Obj | None]:
        """The clauses of one step joined with "and"; returns the last single object named."""
        parts = []
        for goal in goals:
            parts.append(self.clause(goal, form, previous))
            previous = _single(goal)
        return join_and(parts), previous

    def instruction(self, steps: Sequence[Sequence[Goal]], temporal: bool) -> str:
        """The whole instruction: steps in order words if temporal, one joined step if not."""
        if not temporal:
            return self._unordered([g for s in steps for g in s])
        texts: list[str] = []
        previous: Obj | None = None
        once = len(steps) == 2 and self.rng.random() < 0.2
        for k, step_goals in enumerate(steps):
            form: Form = "participle" if once and k == 0 else "base"
            text, previous = self.step(step_goals, form, previous)
            texts.append(text)
        return _ordered(self.rng, texts, once)

    def _unordered(self, goals: Sequence[Goal]) -> str:
        parts: list[str] = []
        previous: Obj | None = None
        for goal in goals:
            parts.append(self.clause(goal, "base", previous))
            previous = _single(goal)
        body = join_and(parts)
        if len(parts) > 1 and (len(body) > 90 or self.rng.random() < 0.25):
            sentences = [sentence(p) + "." for p in parts]
            if self.rng.random() < 0.5:
                sentences[1] = "Also, " + parts[1] + "."
            return " ".join(sentences)
        shape = self.rng.choice(["{}.", "{}.", "Please {}.", "Could you {}?", "Can you {}?"])
        return sentence(shape.format(body))


def _single(goal: Goal) -> Obj | None:
    """The one object a later clause may call "it" (None if the goal names several)."""
    if isinstance(goal, State | Pour):
        return goal.obj
    if isinstance(goal, Move) and len(goal.objects) == 1:
        return goal.objects[0]
    return None


def _ordered(rng: random.Random, texts: list[str], once: bool) -> str:
    if once:
        return sentence(f"once you have {texts[0]}, {texts[1]}.")
    if len(texts) == 2:
        shapes = [
            "{0}, then {1}.",
            "{0}. Then {1}.",
            "First, {0}. Then {1}.",
            "{0}. After that, {1}.",
        ]
        if " and " not in texts[0]:
            shapes.append("{0} and then {1}.")
        shape = rng.choice(shapes)
        return sentence(shape.format(*texts))
    middle = ", then ".join(texts[1:-1])
    shape = rng.choice(
        [
            "{0}, then {1}, then {2}.",
            "First, {0}. Then {1}. Finally, {2}.",
            "{0}. After that, {1}. Finally, {2}.",
        ]
    )
    return sentence(shape.format(texts[0], middle, texts[-1]))


def join_and(parts: Sequence[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    if len(parts) <= 2:
        return " and ".join(parts)
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def sentence(text: str) -> str:
    """Capitalise the first letter of the text and of every sentence in it."""
    out = text[:1].upper() + text[1:]
    for mark in (". ", "? "):
        pieces = out.split(mark)
        out = mark.join(p[:1].upper() + p[1:] for p in pieces)
    return out
